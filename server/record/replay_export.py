"""What a recording becomes outside the console: paper-style figures and a viser scene file.

:func:`diag_series` turns the recorded :class:`~robots.wire.schemas.Diag` messages into arrays,
:func:`plot_recording` draws Fig. 9–14 style plots from them (:mod:`server.runs.figures`), and
:func:`export_viser` writes a ``.viser`` scene recording (viser's ``get_scene_serializer``) that
the viser client plays in a static web page (``index.html?playbackPath=FILE.viser``).
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server.record.replay import Recording, ReplayError

COM_HEIGHT_M = 0.26                     # drawing height of the CoM markers (NAO z_c)


@dataclass(frozen=True)
class DiagSeries:
    """Recorded controller diagnostics; positions (K, 2 robots, 2 axes) in m."""
    t_s: np.ndarray                     # (K,) log time from the recording's start
    com_ref_m: np.ndarray
    zmp_model_m: np.ndarray
    zmp_ref_m: np.ndarray
    rel_disp_m: np.ndarray              # (K,)
    rel_bounds_m: tuple[float, float] | None


def diag_series(recording: Recording) -> DiagSeries:
    """Arrays from every Diag message that has both robots; ReplayError if there are none."""
    rows = [m for m in recording.messages(kinds=["diag"]) if len(m.msg.robots) == 2]
    if not rows:
        raise ReplayError(recording.path, "no Diag messages with both robots: nothing to plot")
    t = np.array([m.log_s - recording.start_s for m in rows])

    def grab(field: str) -> np.ndarray:
        out = np.empty((len(rows), 2, 2))
        for k, m in enumerate(rows):
            for rd in m.msg.robots:
                out[k, rd.robot - 1] = getattr(rd, field)
        return out

    bounds = next((m.msg.rel_disp_bounds_m for m in rows if m.msg.rel_disp_bounds_m), None)
    return DiagSeries(t, grab("com_ref_m"), grab("zmp_model_m"), grab("zmp_ref_m"),
                      np.array([m.msg.rel_disp_m for m in rows]), bounds)


def plot_recording(recording: Recording, path: Path, title: str | None = None) -> DiagSeries:
    """ZMP, ZMP reference and CoM per robot (x) vs time, and the CoM distance Δ, as a PNG."""
    from server.runs.figures import plot_scenario
    s = diag_series(recording)
    plot_scenario(s.t_s, s.com_ref_m[:, :, 0], s.zmp_model_m[:, :, 0], s.zmp_ref_m[:, :, 0],
                  s.rel_disp_m, title or recording.path.stem, path, s.rel_bounds_m)
    return s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def export_viser(recording: Recording, path: Path, fps: float = 30.0) -> int:
    """Write a ``.viser`` scene recording of the CoMs, ZMPs, the carried object and their
    trails at ``fps`` frames per second; returns the number of frames.

    Builds the scene on a throwaway viser server bound to 127.0.0.1 (viser's serializer records
    the messages a server sends); the web client needs no server to play the file.
    """
    import viser
    s = diag_series(recording)
    picks = np.searchsorted(s.t_s, np.arange(0.0, s.t_s[-1] + 1e-9, 1.0 / fps))
    picks = np.unique(np.clip(picks, 0, len(s.t_s) - 1))
    colours = ((31, 119, 180), (214, 39, 40))
    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    try:
        ser = server.get_scene_serializer()
        sc = server.scene
        sc.add_grid("/ground", width=2.0, height=1.0, cell_size=0.05, section_size=0.25)
        for i in (0, 1):
            ref = np.column_stack([s.zmp_ref_m[picks, i], np.full(len(picks), 0.002)])
            com = np.column_stack([s.com_ref_m[picks, i], np.full(len(picks), COM_HEIGHT_M)])
            sc.add_spline_catmull_rom(f"/robot{i + 1}/zmp_ref", ref, color=(120, 120, 120),
                                      thickness=0.002, curve_type="catmullrom", tension=0.0)
            sc.add_spline_catmull_rom(f"/robot{i + 1}/com_path", com, color=colours[i],
                                      thickness=0.003)
        coms = [sc.add_icosphere(f"/robot{i + 1}/com", radius=0.02, color=colours[i])
                for i in (0, 1)]
        zmps = [sc.add_icosphere(f"/robot{i + 1}/zmp", radius=0.01, color=(40, 160, 40))
                for i in (0, 1)]
        obj = sc.add_box("/object", color=(200, 170, 90), dimensions=(0.12, 0.3, 0.03))
        label = sc.add_label("/delta", text="", position=(0.0, 0.0, 0.4))
        prev = 0.0
        for k in picks:
            t = float(s.t_s[k])
            ser.insert_sleep(max(0.0, t - prev))
            prev = t
            for i in (0, 1):
                coms[i].position = (*s.com_ref_m[k, i], COM_HEIGHT_M)
                zmps[i].position = (*s.zmp_model_m[k, i], 0.005)
            mid = s.com_ref_m[k].mean(axis=0)
            obj.position = (float(mid[0]), float(mid[1]), COM_HEIGHT_M + 0.05)
            label.position = (float(mid[0]), float(mid[1]), COM_HEIGHT_M + 0.15)
            label.text = f"t = {t:5.2f} s   Δ = {s.rel_disp_m[k] * 100:+.2f} cm"
        path.write_bytes(ser.serialize())
    finally:
        server.stop()
    return len(picks)
