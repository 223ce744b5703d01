"""`platform track VIDEO -o DIR/trialNN.csv`: a measured trial from a video of a real target.

Angles from the frames (colour segmentation of the star, its coloured arm
and fixed anchors; shake removed with the anchors; pivot and lengths found
from the video), shots from the sound track, bad frames left empty. See
docs/tracking.md. `platform track --demo OUT_DIR` renders a synthetic video
with known truth and tracks it.
"""

from __future__ import annotations

import math
from pathlib import Path

from motorlab.command_spec import Arg, Command
from motorlab.errors import BadInput


def _ints(text: str, option: str) -> list[int]:
    try:
        return [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise BadInput(f"{option} takes comma-separated integers, got {text!r}") from None


def _floats(text: str, option: str) -> list[float]:
    try:
        return [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise BadInput(f"{option} takes comma-separated numbers, got {text!r}") from None


def _settings(args):
    from dataclasses import replace

    from deathstar.video.audio import ShotSettings
    from deathstar.video.paint import parse_hsv
    from deathstar.video.tracker import TrackSettings

    s = TrackSettings()
    for name in ("star", "arm", "anchor", "plate"):
        text = getattr(args, f"hsv_{name}")
        if text:
            s = replace(s, **{name: parse_hsv(text, f"--hsv-{name}")})
    if args.roi:
        roi = _ints(args.roi, "--roi")
        if len(roi) != 4:
            raise BadInput(f"--roi takes X,Y,W,H (four integers, pixels), got {args.roi!r}")
        s = replace(s, roi=tuple(roi))
    shot = ShotSettings()
    if args.shot_threshold is not None:
        if not 0 < args.shot_threshold < 1:
            raise BadInput(f"--shot-threshold is a fraction of the loudest shot in (0, 1), got {args.shot_threshold}")
        shot = replace(shot, rel_peak=args.shot_threshold)
    if args.refractory is not None:
        if not args.refractory >= 0:
            raise BadInput(f"--refractory must be >= 0 seconds, got {args.refractory}")
        shot = replace(shot, refractory_s=args.refractory)
    return s, shot


def _params(items: list[str]) -> dict | None:
    if not items:
        return None
    from motorlab.cliargs import name_values

    from deathstar.dynamics import TABLE1
    from deathstar.target import PARAMETERS

    out = {k: v for k, v in TABLE1.items() if k != "shot_to_departure_s"}
    out.update(name_values(items, [p for p in PARAMETERS if p.name in out]))
    return out


def run(args) -> int:
    if args.demo is not None:
        return run_demo(args.demo)
    if args.video is None or args.out is None:
        raise BadInput("platform track needs VIDEO and -o DIR/trialNN.csv (or --demo OUT_DIR)")
    from deathstar.video.pipeline import track_trial
    from deathstar.video.preview import write_preview

    settings, shot_settings = _settings(args)
    order = _ints(args.order, "--order") if args.order else None
    shots = _floats(args.shots, "--shots") if args.shots else None
    out = track_trial(
        args.video, args.out, order=order, start_dataset=args.start_dataset, settings=settings, shot_settings=shot_settings,
        shot_to_departure_s=args.shot_to_departure, parameters=_params(args.param), shots_video_s=shots,
    )
    _print_summary(out)
    if args.preview:
        tau = out.result.t0_video_s + 0.5
        write_preview(args.video, args.preview, settings, tau, out.result.geometry)
        print(f"preview: {args.preview}")
    return 0


def _print_summary(out) -> None:
    r = out.result
    g = r.geometry
    shots = out.shots.shots
    print(f"{out.angles_csv}: {len(r.frames[r.frames.t >= -1e-9])} frames at {r.fps:.6g} fps")
    print(f"  t = 0 is the first shot heard ({shots[0].t:.4f} s into the video) + shot_to_departure_s ({r.t0_video_s - shots[0].t:g} s)")
    print(f"  shots heard (s from the first frame): {', '.join(f'{s.t:.4f}' for s in shots)}"
          + (f"; {len(out.shots.echoes_rejected)} echo(es) rejected" if out.shots.echoes_rejected else ""))
    pivot = f"pivot ({g.pivot_u:.1f}, {g.pivot_v:.1f}) +- ({g.pivot_sigma_u:.1f}, {g.pivot_sigma_v:.1f})"
    print(f"  geometry (px): {pivot}, L2 {g.L2_px:.1f}, L1 {g.L1_px:.1f} +- {g.L1_sigma_px:.1f} ({g.method}; arc {g.arc_rad:.2f} rad)"
          if g.L1_px else f"  geometry (px): {pivot}, L2 {g.L2_px:.1f} ({g.method})")
    print(f"  anchors (px): " + ", ".join(f"({r.u:.1f}, {r.v:.1f}) area {r.area:.0f}, seen in {r.seen:.0%} of frames" for r in r.anchors))
    rej = {k: v for k, v in r.rejected.items() if k not in ("frames",)}
    print(f"  rejected frames (left empty): {rej.get('total', 0)} of {r.rejected['frames']}"
          + (" (" + ", ".join(f"{k} {v}" for k, v in rej.items() if k != "total") + ")" if rej.get("total") else ""))
    print(f"{out.events_csv}: {len(shots)} shots")
    if not out.plates_complete:
        print("  PLATES NOT GIVEN: only the first shot's plate (4) is filled in; fill in the 'plate' column of the other rows "
              "(the file's 'note' column marks them), or re-run with --order 4,...")
    print(f"{out.sidecar}: geometry, shot times and rejection counts")
    if out.dataset_yaml:
        print(f"{out.dataset_yaml}: lists the trial")


def run_demo(folder: Path) -> int:
    """Render a short synthetic trial with shake, smoke, hulls and echoes; track it; score against the truth."""
    import numpy as np

    from deathstar.video.pipeline import track_trial
    from deathstar.video.renderer import RenderSettings, render_trial

    from motorlab.cliargs import output_dir

    folder = output_dir(folder, "--demo")
    shots = [(-0.1, 4), (0.6, 1), (1.3, 5), (1.9, 2), (2.6, 3)]
    video = folder / "demo.mkv"
    print(f"rendering {video} (320x240, 23.976 fps, 4.5 s of motion) ...")
    rv = render_trial(shots, video, t_end=4.5, settings=RenderSettings(fps=24000 / 1001, gross_occlusions_s=(2.2,), seed=7))
    rv.truth.to_csv(folder / "demo.truth.csv", index=False)
    ds = folder / "dataset"
    ds.mkdir(exist_ok=True)
    for stale in ("dataset.yaml",):
        (ds / stale).unlink(missing_ok=True)
    out = track_trial(video, ds / "trial01.csv", order=[p for _, p in shots], start_dataset=True)
    _print_summary(out)
    f = out.result.frames
    for col in ("theta1", "theta2"):
        err = f[col].to_numpy() - rv.truth[col].to_numpy()
        ok = np.isfinite(err)
        print(f"  {col}: RMS error vs rendered truth {math.sqrt(float(np.mean(err[ok] ** 2))):.4f} rad over {ok.sum()} frames")
    clear = rv.in_view() & (rv.truth.t >= 0).to_numpy()
    kept = np.isfinite(f.theta1.to_numpy()) & np.isfinite(f.theta2.to_numpy())
    print(f"  frames kept where the target is in view (t >= 0): {kept[clear].mean():.1%} of {int(clear.sum())}")
    g = out.result.geometry
    print(f"  pivot: {math.hypot(g.pivot_u - rv.pivot_px[0], g.pivot_v - rv.pivot_px[1]):.2f} px from the rendered pivot "
          f"(stated 1-sigma {g.pivot_sigma_u:.2f}, {g.pivot_sigma_v:.2f} px)")
    found = np.array([s.t for s in out.shots.shots])
    if found.size == rv.shot_times_video_s.size:
        print(f"  shot times: max error {np.abs(found - rv.shot_times_video_s).max() * 1e3:.1f} ms")
    return 0


COMMAND = Command(
    "track",
    help="track theta1/theta2 and shots from a video of a real target into a measured dataset",
    description="Track the star angle theta1 and hinge angle theta2 in VIDEO and detect shots in its sound track; write "
        "the trial as docs/spec/measured-data.md files. t = 0 is the first shot heard plus shot_to_departure_s.",
    run=run,
    args=(
        Arg("video", nargs="?", type=Path, help="video file with an audio track (anything FFmpeg reads)"),
        Arg("-o", "--out", type=Path, metavar="DIR/trialNN.csv", help="trial angle file to write, DIR/trialNN.csv (events and a .tracking.json go beside it)"),
        Arg("--order", metavar="4,1,5,2,3", help="plates in shot order, e.g. 4,1,5,2,3; without it the plate column is left for you to fill"),
        Arg("--start-dataset", action="store_true", help="create DIR/dataset.yaml with this trial (otherwise the trial is added to it)"),
        Arg("--shot-to-departure", type=float, metavar="S", help="seconds from a shot heard to its plate leaving (new dataset; default 0.1)"),
        Arg("--param", action="append", default=[], metavar="NAME=VALUE", help="nominal parameter for a new dataset.yaml (L1, L2, ...)"),
        *(Arg(f"--hsv-{name}", metavar="H0,H1,S0,S1,V0,V1", help=f"OpenCV HSV range of the {what}")
          for name, what in (("star", "star body"), ("arm", "coloured plate-4 arm"),
                             ("anchor", "fixed anchor object(s)"), ("plate", "plates (for L1)"))),
        Arg("--roi", metavar="X,Y,W,H", help="region of interest in pixels (default: the whole frame)"),
        Arg("--preview", type=Path, metavar="PNG", help="write an image of what was segmented, with the fitted pivot"),
        Arg("--shots", metavar="T1,T2,...", help="shot times in seconds from the first frame, instead of detecting them in the audio"),
        Arg("--shot-threshold", type=float, metavar="FRACTION", help="detector threshold as a fraction of the loudest shot (default 0.25)"),
        Arg("--refractory", type=float, metavar="S", help="seconds after a shot in which no new shot is accepted (default 0.1)"),
        Arg("--demo", type=Path, metavar="OUT_DIR", help="render a synthetic video with known truth into OUT_DIR and track it"),
    ),
)
register = COMMAND.register
