"""A rollout as a rerun recording (``.rrd``): scrub through an episode, frame by frame.

:func:`record_rollout` plays one seeded episode
(:func:`~mixedtraffic.evaluation.rollout.run_rollout`)
and writes a ``.rrd`` file holding:

- ``world/road``: the lane edges as static line strips, and static obstacles;
- ``world/vehicles``: one ``Boxes2D`` per vehicle and frame, coloured by class (AV green,
  mission HV magenta, HVs by behaviour: aggressive red, moderate orange, conservative blue,
  others grey), labelled with its id; ``world/velocity``: ``Arrows2D`` of the velocities;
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

**Offline rooms.** The notebook viewer is a web widget whose JavaScript and WebAssembly are
fetched from ``app.rerun.io`` by default. Without internet, set the environment variable
``RERUN_NOTEBOOK_ASSET`` before starting Jupyter: ``inline`` embeds the assets from the
installed ``rerun-notebook`` wheel in the notebook (about 30 MB per output), ``serve-local``
serves them from a local asset server, or give the URL of a ``widget.js`` you host yourself
(``python -m rerun_notebook serve``).
"""

from __future__ import annotations

import argparse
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
    "default_blueprint",
    "entity_rows",
    "event_log",
    "log_rollout",
    "record_rollout",
    "replay_command",
    "replay_main",
    "show",
]

APPLICATION_ID = "mixedtraffic"
SCORE_CAP = 10.0  # [s] TTC shown for "no conflict" when no horizon is known


def default_blueprint(agent_ids: tuple[str, ...] | list[str]) -> rrb.Blueprint:
    """The road view and the event log, beside the speed, reward and safety time series.

    :param agent_ids: the AVs' ids (one reward and one safety tab each)
    """
    rewards = [rrb.TimeSeriesView(origin=f"reward/{a}", name=f"reward {a}") for a in agent_ids]
    safety = [rrb.TimeSeriesView(origin=f"safety/{a}", name=f"TTC {a} [s]") for a in agent_ids]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="world", name="road"),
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
    for frame in rollout.frames:
        _set_time(rec, frame.time, frame.step)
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
                show_labels=False,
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
        rec.save(path, default_blueprint=default_blueprint(rollout.agent_ids))
        log_rollout(rec, rollout)
        rec.flush()
    finally:
        rec.disconnect()
    return rollout


def show(path: str | Path, width: int | str = "auto", height: int | str = 600) -> Any:
    """Replay a saved ``.rrd`` in a notebook with the rerun notebook viewer.

    The viewer widget is returned: leave it last in a cell to display it. See the module
    docstring for ``RERUN_NOTEBOOK_ASSET`` in rooms without internet.

    :param path: a file written by :func:`record_rollout`
    :param width: viewer width [px] or "auto"
    :param height: viewer height [px] or "auto"
    :raises FileNotFoundError: if there is no such file
    """
    from rerun.notebook import Viewer

    data = _checked(path).read_bytes()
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
