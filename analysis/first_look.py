# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # First look at a pilot session
#
# Opens one session log and answers the questions to ask right after a
# session: did everything get logged, did the display keep time, what did
# the participant do in each trial, and does the target move as it should?
#
# The log is `$MOTORLAB_LOG` if set, else the newest `.mcap` under `runs/`
# (`platform run protocols/pilot.yaml` writes one there). Figures are saved
# as PNG into `$MOTORLAB_FIGURES` if set, else `figures/first_look/`
# (gitignored).

# %%
import pandas as pd

from motorlab_analysis import figures, load_session
from motorlab_analysis.loader import logs_from_env
from motorlab_analysis.summary import hit_offsets, shot_table, trial_summary

pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 30)

figure_dir = figures.figures_dir("first_look")
(log_path,) = logs_from_env("MOTORLAB_LOG", newest_only=True)
data = load_session(log_path)
print(f"log: {log_path}")

# %% [markdown]
# ## The session: who, when, with what software; was the log complete?
# A `torn` log (the program died) still loads everything that was complete.

# %%
session = data.sessions.iloc[0]
print(session.to_string())
if session["torn"]:
    print(f"\nWARNING: torn log, salvaged {session['n_messages']} messages ({session['torn_reason']})")

# %% [markdown]
# ## What was logged: messages per topic

# %%
counts = pd.Series({topic: len(data[topic]) for topic in data.topics}, name="rows")
print(counts.to_string())

# %% [markdown]
# ## Display timing: dropped frames (flip interval above 1.2 frame periods)

# %%
frames = data.frames
if len(frames) and "dropped" in frames.columns:
    interval_ms = frames["interval_ns"].dropna() / 1e6
    print(f"frames: {len(frames)}, dropped: {int(frames['dropped'].sum())}, "
          f"interval median {interval_ms.median():.2f} ms, 99th percentile {interval_ms.quantile(0.99):.2f} ms")
else:
    print("no /render/frames in this log")

# %% [markdown]
# ## One row a trial
# Splits run from the activator hit to the first shot, then shot to shot;
# total time is activator hit to last shot (it includes the activator
# delay), motion time is from the star's release (motion start) to the last
# shot. Shots in the activator delay (the star held) have negative trial times.

# %%
shots = shot_table(data)
trials = trial_summary(data)
columns = ["trial_index", "block", "condition", "practice", "status", "n_shots", "n_hits", "n_misses",
           "plate_order", "first_shot_s", "total_time_s", "motion_time_s", "mean_split_s"]
print(trials[[c for c in columns if c in trials.columns]].to_string(index=False))
print(f"\ntrials: {len(trials)}, completed: {(trials['status'] == 'completed').sum()}, "
      f"shots: {len(shots)}, hits: {int(shots['hit'].sum()) if len(shots) else 0}")

# %% [markdown]
# ## Sensor latency of the resolved hits

# %%
hits = data.hits
if len(hits) and "latency_s" in hits.columns:
    print((hits["latency_s"].dropna() * 1e3).describe().rename("latency (ms)").to_string())

# %% [markdown]
# ## The target's motion with the shots (paper Figs. 5-7) and the plate paths (Fig. 10)
# Dashed: the Death Star model with each plate leaving 0.1 s after its hit. The
# target as run can only drop a plate once the camera has reported the hit,
# so the model leads the run by what the sensor latency changed (the figure
# says by how much).

# %%
fig_angles = figures.plot_angles(data, model=True) if len(data.state) else None
figures.show(fig_angles)
print("saved", figures.save_into(figure_dir, "angles", fig_angles))

# %%
fig_plates = figures.plot_plate_trajectories(data) if len(data.shapes) else None
figures.show(fig_plates)
print("saved", figures.save_into(figure_dir, "plates", fig_plates))

# %% [markdown]
# ## Where the shots landed on the plates

# %%
offsets = hit_offsets(data, shots)
if len(offsets):
    on_plate = offsets[offsets["hit"].astype(bool)]
    print(f"hits: median distance from the plate centre {on_plate['r_over_radius'].median():.2f} radii")
fig_offsets = figures.plot_hit_offsets(data, offsets) if len(offsets) else None
figures.show(fig_offsets)
print("saved", figures.save_into(figure_dir, "hit_offsets", fig_offsets))

# %%
print("first look done")
