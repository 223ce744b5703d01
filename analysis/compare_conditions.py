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
# compare fairly) and splits. The logs are `$MOTORLAB_LOGS` (files or
# directories, separated by `:`) if set, else every `.mcap` under `runs/`.

# %%
import numpy as np
import pandas as pd

from motorlab_analysis import figures, load_session
from motorlab_analysis.loader import logs_from_env
from motorlab_analysis.summary import aggregate, shot_table, trial_summary

pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 30)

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
# ## Within-participant differences in motion time
# `total_time_s` runs from the activator hit, so it contains the activator
# delay, which the delay conditions set on purpose: comparing it across them
# would measure the protocol, not the shooter. `motion_time_s` runs from
# the start of motion to the last shot, the same for every condition. For
# each pair of conditions: the difference (a - b) with a 95 % interval and
# d_z over participants when at least three did both, else a trial-level
# estimate for these participants only, labelled as such
# (`motorlab_analysis.compare`).

# %%
from motorlab_analysis.compare import condition_differences

completed = experimental[experimental["status"] == "completed"]
wide = completed.pivot_table(index="participant", columns="condition", values="motion_time_s", aggfunc="mean")
print(wide.to_string())
pairwise = condition_differences(completed, "motion_time_s")
if len(pairwise):
    print()
    print(pairwise.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
else:
    print("\nno pair of conditions was done by the same participant")

# %% [markdown]
# ## Split-time distributions by condition

# %%
fig_splits = figures.plot_split_distributions(shots, by="condition")
figures.show(fig_splits)

# %% [markdown]
# ## Where shots landed, by condition

# %%
fig_offsets = figures.plot_hit_offsets(data) if len(data.shapes) else None
figures.show(fig_offsets)

# %%
summary_numbers = {
    "participants": len(data.participants),
    "experimental_trials": int(len(experimental)),
    "conditions": int(per_condition["condition"].nunique()) if len(per_condition) else 0,
    "mean_split_s": float(np.nanmean(shots["split_s"])) if len(shots) else float("nan"),
}
print("compare conditions done:", summary_numbers)
