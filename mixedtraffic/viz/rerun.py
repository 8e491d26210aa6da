"""A rollout as a rerun recording (``.rrd``): scrub through an episode, frame by frame.

:func:`record_rollout` plays one seeded episode
(:func:`~mixedtraffic.evaluation.rollout.run_rollout`)
and writes a ``.rrd`` file holding:

- ``world/road``: the lane edges as static line strips, and static obstacles;
- ``world/vehicles``: one ``Boxes2D`` per vehicle and frame, coloured by class (AV green,
  mission HV magenta, HVs by behaviour: aggressive red, moderate orange, conservative blue,
  others grey), labelled with its id (shown on hover); ``world/labels``: the AVs' and the
  mission car's ids, always shown; ``world/velocity``: ``Arrows2D`` of the velocities;
  ``world/follow``: the mission car's position along the road, which the road view follows;
- ``speed/<av>`` [m/s], ``reward/<av>/<term>`` (every key of ``info["reward_terms"]``, such
  as ``ego/speed`` or ``social/sympathy``, and ``total``), and ``safety/<av>/<ACTION>``: the
  TTC score of each meta-action [s], capped at the mask's horizon (inf = no conflict), beside
  ``safety/<av>/threshold``;
- ``events``: a ``TextLog`` of the actions (INFO), the mask's interventions "original →
  replacement" with their TTC (WARN), crashes (ERROR) and mission events.

Two timelines: ``time`` (simulation time [s]) and ``step`` (policy decision index). The file
also holds a default blueprint (:func:`default_blueprint`): the 2D road view above the event
log, beside the speed, reward and safety time series.

``show(path)`` replays a saved file in a notebook with the rerun notebook viewer; the command
``mixedtraffic replay FILE`` opens it in the native viewer (:func:`replay_command`).

**Offline rooms.** The notebook viewer is a web widget whose JavaScript and WebAssembly the
browser must load. :func:`show` serves them from this machine by default (``assets="local"``:
rerun-notebook's asset server on localhost, started once, from the installed wheel), so the
viewer works without internet and nothing large is saved in the notebook. :func:`viewer_assets`
switches, with no restart, to ``"hosted"`` (``app.rerun.io``, rerun's own default) or
``"inline"`` (embedded in each viewer output, about 30 MB: for a browser on another machine than
the kernel, offline). If ``RERUN_NOTEBOOK_ASSET`` is set, rerun's own choice stands until
:func:`viewer_assets` or ``show(assets=...)`` is called.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shlex
import subprocess
import sys
import uuid
from collections import Counter
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mixedtraffic.actions import ACTIONS
from mixedtraffic.evaluation.records import Rollout
from mixedtraffic.evaluation.rollout import run_rollout
from mixedtraffic.safety.mask import SafetyMask

__all__ = [
    "APPLICATION_ID",
    "VIEWER_ASSETS",
    "default_blueprint",
    "entity_rows",
    "event_log",
    "log_rollout",
    "record_rollout",
    "replay_command",
    "replay_main",
    "show",
    "viewer_assets",
]

APPLICATION_ID = "mixedtraffic"
SCORE_CAP = 10.0  # [s] TTC shown for "no conflict" when no horizon is known


FOLLOW_HALF_WIDTH = 60.0  # [m] the road view shows this far behind and ahead of the followed car


def default_blueprint(
    agent_ids: tuple[str, ...] | list[str],
    y_range: tuple[float, float] | None = None,
    half_width: float = FOLLOW_HALF_WIDTH,
) -> rrb.Blueprint:
    """The road view and the event log, beside the speed, reward and safety time series.

    The road view's first tab follows the mission car (``world/follow``, logged by
    :func:`log_rollout`) over ``2 × half_width`` metres, so that cars are drawn a few dozen pixels
    long with their labels; the second tab shows the whole road.

    :param agent_ids: the AVs' ids (one reward and one safety tab each)
    :param y_range: the lateral extent of the road [m] (default: rerun fits it)
    :param half_width: how far behind and ahead of the followed car the view reaches [m]
    """
    rewards = [rrb.TimeSeriesView(origin=f"reward/{a}", name=f"reward {a}") for a in agent_ids]
    safety = [rrb.TimeSeriesView(origin=f"safety/{a}", name=f"TTC {a} [s]") for a in agent_ids]
    bounds = rrb.VisualBounds2D(x_range=(-half_width, half_width), y_range=y_range)
    road = rrb.Tabs(
        rrb.Spatial2DView(
            origin="world/follow",
            contents="/world/**",
            name="road (following the mission car)",
            visual_bounds=bounds,
        ),
        rrb.Spatial2DView(origin="world", name="whole road"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                road,
                rrb.TextLogView(origin="events", name="events"),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="speed", name="AV speed [m/s]"),
                rrb.Tabs(*rewards),
                rrb.Tabs(*safety),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _road_y_range(rollout: Rollout, margin: float = 2.0) -> tuple[float, float] | None:
    """The lateral extent of the lanes [m], with a margin."""
    edges = _lane_edges(rollout)
    if not edges:
        return None
    y = np.concatenate([edge[:, 1] for edge in edges])
    return float(y.min() - margin), float(y.max() + margin)


def _lane_edges(rollout: Rollout) -> list[np.ndarray]:
    edges: list[np.ndarray] = []
    if rollout.road is None:
        return edges
    for line, width in zip(rollout.road.centrelines, rollout.road.widths, strict=True):
        tangent = np.gradient(line, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        edges += [line + 0.5 * width * normal, line - 0.5 * width * normal]
    return edges


def _set_time(rec: rr.RecordingStream, time: float, step: int) -> None:
    rec.set_time("time", duration=time)
    rec.set_time("step", sequence=step)


def log_rollout(rec: rr.RecordingStream, rollout: Rollout, arrow_time: float = 0.3) -> None:
    """Log a recorded rollout into an open recording stream.

    :param rec: the stream (its sink, file or viewer, is the caller's)
    :param rollout: a :class:`~mixedtraffic.evaluation.records.Rollout`
    :param arrow_time: velocity arrows show the distance covered in this time [s]
    """
    _log_road(rec, rollout)
    _log_frames(rec, rollout, arrow_time)
    for record in rollout.steps:
        _log_step(rec, rollout, record)


def _log_road(rec: rr.RecordingStream, rollout: Rollout) -> None:
    """The lanes and the static obstacles, once."""
    rec.log(
        "world/road/lanes",
        rr.LineStrips2D(_lane_edges(rollout), colors=[150, 150, 150], radii=0.1),
        static=True,
    )
    if len(rollout.obstacles):
        rec.log(
            "world/road/obstacles",
            rr.Boxes2D(
                centers=rollout.obstacles[:, :2],
                sizes=rollout.obstacles[:, 2:],
                colors=[90, 90, 90],
            ),
            static=True,
        )


def _log_frames(rec: rr.RecordingStream, rollout: Rollout, arrow_time: float) -> None:
    """Every recorded frame: the vehicles as boxes (crashed ones labelled ✕) and their
    velocities."""
    half_sizes = np.stack([rollout.length, rollout.width], axis=1) / 2
    colours = rollout.colours
    avs = [int(slot) for slot in rollout.agents]
    missions = [k for k, kind in enumerate(rollout.classes) if kind == "mission"]
    named = avs + missions  # the ids always drawn
    followed = (missions or avs)[0] if missions or avs else None  # the mission car, else an AV
    for frame in rollout.frames:
        _set_time(rec, frame.time, frame.step)
        if followed is not None:  # the frame the road view follows: along the road only
            x = float(frame.position[followed, 0])
            rec.log("world/follow", rr.Transform3D(translation=[x, 0.0, 0.0]))
        labels = [
            f"{vid} ✕" if crashed else vid
            for vid, crashed in zip(rollout.ids, frame.crashed, strict=True)
        ]
        rec.log(
            "world/vehicles",
            rr.Boxes2D(
                centers=frame.position,
                half_sizes=half_sizes,
                colors=colours,
                labels=labels,
                show_labels=False,  # ids on hover: rerun draws no labels for this many boxes
            ),
        )
        rec.log(  # the AVs' and the mission car's ids, always drawn
            "world/labels",
            rr.Points2D(
                frame.position[named],
                labels=[labels[k] for k in named],
                colors=colours[named],
                radii=0.3,
                show_labels=True,
            ),
        )
        rec.log(
            "world/velocity",
            rr.Arrows2D(
                origins=frame.position, vectors=arrow_time * frame.velocity, colors=colours
            ),
        )


def _log_step(rec: rr.RecordingStream, rollout: Rollout, record: Any) -> None:
    """One decision: speeds and TTC scores at decision time, the actions and the mask's
    interventions; one policy period later, the rewards, the crashes and the mission's end."""
    cap = rollout.safety_horizon or SCORE_CAP
    agents = rollout.agent_ids
    _set_time(rec, record.time, record.step)
    for i, av in enumerate(agents):
        rec.log(f"speed/{av}", rr.Scalars(float(record.speeds[i])))
        if record.safety_scores is not None:
            for a, name in enumerate(ACTIONS):
                rec.log(
                    f"safety/{av}/{name}", rr.Scalars(float(min(record.safety_scores[i, a], cap)))
                )
            if rollout.safety_threshold is not None:
                rec.log(f"safety/{av}/threshold", rr.Scalars(rollout.safety_threshold))
    actions = ", ".join(f"{av} {ACTIONS[a]}" for av, a in zip(agents, record.executed, strict=True))
    rec.log("events", rr.TextLog(f"step {record.step}: {actions}", level=rr.TextLogLevel.INFO))
    for intervention in record.interventions:
        rec.log(
            "events",
            rr.TextLog(
                f"mask: {agents[intervention.agent]} {ACTIONS[intervention.original]} "
                f"(TTC {intervention.original_score:.2f} s) → {ACTIONS[intervention.replacement]} "
                f"(TTC {intervention.replacement_score:.2f} s)",
                level=rr.TextLogLevel.WARN,
            ),
        )
    _set_time(rec, record.time + rollout.policy_period, record.step + 1)
    for i, av in enumerate(agents):
        rec.log(f"reward/{av}/total", rr.Scalars(record.rewards[i]))
        for name, value in (record.reward_terms[i] if record.reward_terms else {}).items():
            rec.log(f"reward/{av}/{name}", rr.Scalars(float(value)))
    for vid in record.new_crashes:
        rec.log("events", rr.TextLog(f"crash: {vid}", level=rr.TextLogLevel.ERROR))
    if record.mission["step"] == record.step + 1:
        accomplished = record.mission["status"] == "accomplished"
        rec.log(
            "events",
            rr.TextLog(
                f"mission {record.mission['status']} at t = {record.mission['time']:.0f} s",
                level=rr.TextLogLevel.INFO if accomplished else rr.TextLogLevel.WARN,
            ),
        )


def record_rollout(
    env: gym.Env[Any, Any],
    policy: Any,
    path: str | Path,
    seed: int,
    mask: SafetyMask | bool | None = None,
    substeps: bool = True,
    recording_id: str | None = None,
) -> Rollout:
    """Play one seeded episode and write it to a ``.rrd`` file with the default blueprint.

    :param env: a mixed-traffic env
    :param policy: a scripted ``policy(scene)``, a Policy or an SB3-style model
        (see :func:`~mixedtraffic.policies.as_policy`)
    :param path: the ``.rrd`` file to write (folders are created)
    :param seed: episode seed
    :param mask: the safety mask to apply (a SafetyMask, or True for the env's own), its
        interventions logged; None: no mask is applied (see
        :func:`~mixedtraffic.evaluation.rollout.run_rollout`)
    :param substeps: log every simulation frame (smooth scrubbing), not only decisions
    :param recording_id: rerun recording id (default: a fresh UUID)
    :return: the recorded rollout
    """
    rollout = run_rollout(env, policy, seed, mask=mask, substeps=substeps)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or str(uuid.uuid4()))
    try:
        blueprint = default_blueprint(rollout.agent_ids, y_range=_road_y_range(rollout))
        rec.save(path, default_blueprint=blueprint)
        log_rollout(rec, rollout)
        rec.flush()
    finally:
        rec.disconnect()
    return rollout


VIEWER_ASSETS = ("local", "hosted", "inline")
"""Where the notebook viewer's JavaScript and WebAssembly come from (:func:`viewer_assets`)."""

_assets: dict[str, str] = {}  # "mode": the mode set up last; "local"/"inline": the widget source


def viewer_assets(mode: str = "local") -> str:
    """Choose where the browser loads the notebook viewer from; the next :func:`show` uses it.

    - ``"local"``: a server on this machine (localhost, a free port, started once) serves the
      files of the installed ``rerun-notebook`` wheel. Offline, nothing large in the notebook;
      the browser must run on the kernel's machine (a laptop, a workshop room).
    - ``"hosted"``: ``app.rerun.io`` (rerun's default): the browser needs internet.
    - ``"inline"``: the files travel inside each viewer output (about 30 MB each, also in a
      notebook saved with its outputs): offline, with the kernel on another machine.

    No restart is needed: it sets the source of the viewers created from now on.

    :param mode: one of :data:`VIEWER_ASSETS`
    :return: the widget's source: a ``widget.js`` URL, or ``"inline"``
    :raises ValueError: for another mode
    """
    if mode not in VIEWER_ASSETS:
        raise ValueError(
            f"mode={mode!r} is not a viewer asset source; choose one of {VIEWER_ASSETS}"
        )
    import rerun_notebook

    if mode == "local":
        if "local" not in _assets:
            from rerun_notebook.asset_server import serve_assets

            with contextlib.redirect_stdout(io.StringIO()):  # its start-up lines are not the user's
                address = serve_assets(bind_address="localhost", port=0, background=True)
            _assets["local"] = f"http://localhost:{address[1]}/widget.js"
        source = _assets["local"]
    elif mode == "hosted":
        source = f"https://app.rerun.io/version/{rerun_notebook.__version__}/notebook/widget.js"
    else:
        if "inline" not in _assets:
            _assets["inline"] = rerun_notebook._inline_widget()
        source = _assets["inline"]
    # rerun-notebook reads these module globals when a viewer is created: the widget's ES module
    # and whether to show the "failed to fetch" banner, which checks hosted URLs only.
    rerun_notebook.Viewer._esm = source
    rerun_notebook.ESM_MOD = source
    rerun_notebook.ASSET_ENV = source if mode == "hosted" else mode
    rerun_notebook.ASSET_IS_URL = mode == "hosted"
    _assets["mode"] = mode
    return source if mode != "inline" else "inline"


def show(
    path: str | Path,
    width: int | str = "auto",
    height: int | str = 600,
    assets: str | None = None,
) -> Any:
    """Replay a saved ``.rrd`` in a notebook with the rerun notebook viewer.

    The viewer widget is returned: leave it last in a cell to display it.

    :param path: a file written by :func:`record_rollout`
    :param width: viewer width [px] or "auto"
    :param height: viewer height [px] or "auto"
    :param assets: where the browser loads the viewer from (:func:`viewer_assets`); None: the
        source chosen last, else ``RERUN_NOTEBOOK_ASSET`` if set, else ``"local"``
    :raises FileNotFoundError: if there is no such file
    :raises ValueError: for an unknown ``assets``
    """
    data = _checked(path).read_bytes()
    if assets is not None:
        viewer_assets(assets)
    elif "mode" not in _assets and "RERUN_NOTEBOOK_ASSET" not in os.environ:
        viewer_assets("local")
    from rerun.notebook import Viewer

    viewer = Viewer(width=width, height=height, use_global_recording=False)  # type: ignore[arg-type]
    # The widget queues the bytes until the browser side is ready (recording and blueprint).
    viewer._viewer.send_rrd(data)
    return viewer


_RRD_MAGIC = (b"RRF2",)  # the first bytes of a rerun recording (rerun-sdk 0.41)


def _checked(path: str | Path) -> Path:
    """``path`` if it is a rerun recording, else a FileNotFoundError or ValueError naming it."""
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"path={str(path)!r} is not a file; record one with record_rollout")
    with file.open("rb") as handle:
        magic = handle.read(4)
    if magic not in _RRD_MAGIC:
        raise ValueError(
            f"path={str(path)!r} is not a rerun recording (.rrd): it does not start with RRF2"
        )
    return file


def replay_command(path: str | Path) -> list[str]:
    """The command that opens a ``.rrd`` in rerun's native viewer (rerun's own CLI).

    The viewer's server for logging SDKs listens on this machine only (``--bind 127.0.0.1``;
    rerun's default is every interface).

    :raises FileNotFoundError: if there is no such file
    """
    return [sys.executable, "-m", "rerun", "--bind", "127.0.0.1", str(_checked(path))]


def has_display() -> bool:
    """Whether a native window can open: always on macOS and Windows, else with X11 or Wayland."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def replay_main(args: argparse.Namespace) -> int:
    """``mixedtraffic replay FILE [--dry-run]``: open a recording in rerun's native viewer.

    Prints the viewer command; ``--dry-run`` stops there. Without a display it says how else to
    view the file and exits with status 1 instead of starting a viewer that cannot open.
    """
    try:
        command = replay_command(args.file)
    except (FileNotFoundError, ValueError) as error:
        print(f"mixedtraffic replay: {error}", file=sys.stderr)
        return 2
    print(shlex.join(command))
    if args.dry_run:
        return 0
    if not has_display():
        print(
            "mixedtraffic replay: no display here (neither DISPLAY nor WAYLAND_DISPLAY is set). "
            "View the "
            "file in one of these ways:\n  - on a machine with a display: rerun "
            f"{shlex.quote(str(args.file))}\n"
            f"  - in a notebook: mixedtraffic.viz.rerun.show({str(args.file)!r})\n"
            "  - in a browser: python -m rerun --bind 127.0.0.1 --web-viewer "
            f"{shlex.quote(str(args.file))}, "
            "then open the address it prints",
            file=sys.stderr,
        )
        return 1
    return subprocess.run(command, check=False).returncode


def entity_rows(path: str | Path) -> dict[str, int]:
    """Rows logged per entity path in a ``.rrd`` (static entities count 0), read back with
    :class:`rerun.chunk.RrdReader`."""
    from rerun.chunk import RrdReader

    rows: Counter[str] = Counter()
    for chunk in RrdReader(_checked(path)).stream().to_chunks():
        rows[chunk.entity_path] += 0 if chunk.is_static else chunk.num_rows
    return dict(rows)


def event_log(path: str | Path) -> list[tuple[float, str, str]]:
    """The ``events`` TextLog of a ``.rrd``: (time [s], level, text), in time order."""
    from rerun.chunk import RrdReader

    events: list[tuple[float, str, str]] = []
    for chunk in RrdReader(_checked(path)).stream().to_chunks():
        if chunk.entity_path != "/events":
            continue
        table = chunk.to_record_batch().to_pydict()
        for time, level, text in zip(
            table["time"], table["TextLog:level"], table["TextLog:text"], strict=True
        ):
            seconds = time.total_seconds() if hasattr(time, "total_seconds") else float(time) / 1e9
            events.append((seconds, level[0], text[0]))
    events.sort(key=lambda event: event[0])
    return events
