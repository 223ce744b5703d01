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
# # Compare conditions across participants
#
# Pools every session log of a study, keeps the experimental (non-practice)
# trials, and compares conditions within participants: completion, hit
# rate, motion time (from the start of motion, so that delay conditions
# compare fairly), departure time (from the first plate's departure) and
# splits, and shows what the shooter faced at the first shot in each
# condition. The logs are `$MOTORLAB_LOGS` (files or directories,
# separated by `:`) if set, else every `.mcap` under `runs/`. Figures are
# saved as PNG into `$MOTORLAB_FIGURES` if set, else
# `figures/compare_conditions/` (gitignored).

# %%
import numpy as np
import pandas as pd

from motorlab_analysis import figures, load_session
from motorlab_analysis.loader import logs_from_env
from motorlab_analysis.summary import aggregate, shot_table, trial_summary

pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 30)

figure_dir = figures.figures_dir("compare_conditions")
paths = logs_from_env("MOTORLAB_LOGS")
data = load_session(paths)
print(f"{len(data.sessions)} session logs, participants: {', '.join(data.participants)}")
torn = data.sessions[data.sessions["torn"]]
if len(torn):
    print(f"torn logs (partly salvaged): {', '.join(torn['session'])}")

# %% [markdown]
# ## Experimental trials only
# Practice trials are for learning the task; aborted trials have no score.

# %%
shots_all = shot_table(data)
trials_all = trial_summary(data)
experimental = trials_all[~trials_all["practice"].astype(bool)] if "practice" in trials_all else trials_all
shots = shots_all[shots_all.set_index(["session", "trial_index", "attempt"]).index.isin(
    experimental.set_index(["session", "trial_index", "attempt"]).index)]
print(f"trials: {len(trials_all)} in all, {len(experimental)} experimental, "
      f"{(experimental['status'] == 'completed').sum()} completed")

# %% [markdown]
# ## Per participant and condition

# %%
per_participant = aggregate(experimental, by=("participant", "condition"))
print(per_participant[["participant", "condition", "n_trials", "n_completed", "hit_rate",
                       "mean_motion_time_s", "mean_split_s"]].to_string(index=False))

# %% [markdown]
# ## Per condition, pooled over participants

# %%
per_condition = aggregate(experimental, by=("condition",))
print(per_condition[["condition", "n_trials", "completion_rate", "hit_rate", "mean_motion_time_s",
                     "mean_total_time_s", "mean_split_s"]].to_string(index=False))

# %% [markdown]
# ## What the shooter faced: the star at the first shot
# The activator releases the star at the end of the delay (pilot.yaml holds
# it raised until then). A shot in the delay meets the star held still; a
# later one meets it swinging. Per condition (practice apart): the share of
# first shots at the held star and the hinge's angle and rate then
# (`motorlab_analysis.star_state`).

# %%
from motorlab_analysis.star_state import by_condition, star_at_shots

faced = star_at_shots(data, trials_all, shots_all)
if len(faced):
    print(by_condition(faced)[["practice", "condition", "n_trials", "activator_delay_s", "first_shot_t_mean",
                               "first_shot_held_share", "first_shot_hinge_deg_mean",
                               "first_shot_abs_hinge_rate_dps_mean"]].to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    print("saved", figures.save_into(figure_dir, "star_at_first_shot", figures.plot_star_at_first_shot(faced)))
else:
    print("no Death Star state logged: nothing to show")

# %% [markdown]
# ## Within-participant differences in motion and departure time
# `total_time_s` runs from the activator hit, so it contains the activator
# delay, which the delay conditions set on purpose: comparing it across them
# would measure the protocol, not the shooter. `motion_time_s` runs from
# the start of motion (the release) to the last shot, the same clock for
# every condition: the measure compared here. `departure_time_s` runs from
# the first plate's departure (the measured-data convention's t = 0) to the
# last shot; it is shown beside it. For each pair of conditions: the
# difference (a - b) with a 95 % interval and effect sizes, on the basis
# the design allows (`motorlab_analysis.compare`): a mixed model over trials
# within participants (at least 5 participants), the participants' mean
# differences with a t interval and d_z (3-4), or, with fewer, a trial-level
# bootstrap that describes these participants only and says so.

# %%
from motorlab_analysis.compare import MIN_PARTICIPANTS, condition_differences

completed = experimental[experimental["status"] == "completed"]
for measure in ("motion_time_s", "departure_time_s"):
    print(f"\n{measure}, mean per participant and condition:")
    print(completed.pivot_table(index="participant", columns="condition", values=measure, aggfunc="mean").to_string())
    pairwise = condition_differences(completed, measure)
    if len(pairwise):
        print(pairwise.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        if (pairwise["n_participants"] < MIN_PARTICIPANTS).any():
            print(f"WARNING: fewer than {MIN_PARTICIPANTS} participants did these pairs: the intervals describe "
                  "these participants' trials only, not people in general.")
    else:
        print("no pair of conditions was done by the same participant")

# %% [markdown]
# ## Split-time distributions by condition

# %%
fig_splits = figures.plot_split_distributions(shots, by="condition")
figures.show(fig_splits)
print("saved", figures.save_into(figure_dir, "splits_by_condition", fig_splits))

# %% [markdown]
# ## Where shots landed, by condition

# %%
fig_offsets = figures.plot_hit_offsets(data) if len(data.shapes) else None
figures.show(fig_offsets)
print("saved", figures.save_into(figure_dir, "hit_offsets", fig_offsets))

# %%
summary_numbers = {
    "participants": len(data.participants),
    "experimental_trials": int(len(experimental)),
    "conditions": int(per_condition["condition"].nunique()) if len(per_condition) else 0,
    "mean_split_s": float(np.nanmean(shots["split_s"])) if len(shots) else float("nan"),
}
print("compare conditions done:", summary_numbers)
