"""Pictures of an episode: a top-down PNG and a GIF animation (Pillow).

The GIF shows, per frame set: the room, the drone with its four sensor
wedges (45 deg, drawn to ``wedge_range``) and the blind wedges between them,
the person, the recent paths, and beside it the policy's smoothed PoC over
the 32 body-frame segments when its diagnostics carry one (``smoothed``).
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon, Wedge  # noqa: E402

from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES, SEGMENT_WIDTH  # noqa: E402
from catchme.policy.frames import FOV_DEG, SENSOR_ANGLES  # noqa: E402

PERSON_COLOURS = ("tab:red", "tab:orange", "tab:purple")


def _room(ax, world):
    for (a, b) in world.seg:
        ax.plot([a[0], b[0]], [a[1], b[1]], color="k", lw=2, solid_capstyle="round")
    for cx, cy, hx, hy, yaw, _ in world.tops:
        c, s = math.cos(yaw), math.sin(yaw)
        pts = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
        ax.add_patch(Polygon(pts + (cx, cy), closed=True, color="0.6"))
    x0, y0, x1, y1 = world.bounds
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_topdown(traj, scenario, path):
    """Write the top-down plot (room, paths, start, end, crash point) to ``path``."""
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
    _room(ax, scenario.world)
    xy = traj.pose[:, :2]
    ax.plot(xy[:, 0], xy[:, 1], color="tab:blue", lw=1.2, label="drone")
    ax.plot(*scenario.start, "o", color="tab:blue", ms=6)
    for j in range(traj.people.shape[1]):
        p = traj.people[:, j]
        col = PERSON_COLOURS[j % len(PERSON_COLOURS)]
        ax.plot(p[:, 0], p[:, 1], color=col, lw=1.0, alpha=0.8, label=f"person {j}")
        ax.plot(*p[0], "s", color=col, ms=5)
        if len(p):
            ax.add_patch(Circle(p[-1], scenario.people[j].params.radius, fill=False, color=col))
    if traj.crash_point is not None:
        ax.plot(*traj.crash_point, "x", color="k", ms=12, mew=2.5, label=f"{traj.outcome}")
    ax.set_title(f"{traj.scenario}, seed {traj.seed}: {traj.outcome} after "
                 f"{traj.flight_time:.1f} s, min sep {traj.min_separation:.2f} m", fontsize=9)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def animate(traj, scenario, path, fps=10, max_frames=400, wedge_range=2.0, trail=3.0):
    """Write the GIF animation to ``path``.

    The static parts (room, axes, ticks) are drawn once; every frame redraws
    only the moving artists onto a copy of that background (blitting), and
    Pillow writes the frames: about ten times faster than a full redraw a frame.

    Parameters
    ----------
    traj : Trajectory
        The episode.
    scenario : Scenario
        Its scenario (for the room and the radii).
    path : str or pathlib.Path
        Output file (.gif).
    fps : int
        Frames per second of the GIF; the episode plays at real time when it
        has fewer than ``max_frames`` at this rate, faster otherwise.
    max_frames : int
        Cap on the GIF length (size and time to write).
    wedge_range : float
        Drawn length of the sensor wedges (m), a picture choice.
    trail : float
        Seconds of path drawn behind drone and person.
    """
    from PIL import Image

    if not len(traj.t):
        return
    n_gif = int(min(max_frames, max(2, traj.t[-1] * fps)))
    idx = np.linspace(0, len(traj.t) - 1, n_gif).astype(int)
    has_poc = any(d.get("smoothed") is not None for d in traj.diagnostics)
    fig = plt.figure(figsize=(9.0, 4.6), dpi=80)
    ax = fig.add_subplot(1, 2, 1)
    _room(ax, scenario.world)
    pax = fig.add_subplot(1, 2, 2, projection="polar")
    pax.set_theta_zero_location("N")  # the drone's front up
    pax.set_ylim(0, 1)
    pax.set_title("smoothed PoC, body frame, front up" if has_poc else "no PoC in diagnostics",
                  fontsize=9)
    n_trail = int(trail / (traj.t[1] - traj.t[0])) if len(traj.t) > 1 else 1
    dyn = []

    def add(artist):
        artist.set_animated(True)
        dyn.append(artist)
        return artist

    drone_line = add(ax.plot([], [], color="tab:blue", lw=1)[0])
    half = FOV_DEG / 2
    wedges = [(add(ax.add_patch(Wedge((0, 0), wedge_range, 0, 1, color="tab:green", alpha=0.18))),
               add(ax.add_patch(Wedge((0, 0), wedge_range, 0, 1, color="0.5", alpha=0.12))))
              for _ in SENSOR_ANGLES]
    body = add(ax.add_patch(Circle((0, 0), scenario.drone_radius, color="tab:blue")))
    nose = add(ax.plot([], [], color="tab:blue", lw=2)[0])
    n_people = traj.people.shape[1]
    p_lines = [add(ax.plot([], [], color=PERSON_COLOURS[j % 3], lw=1)[0]) for j in range(n_people)]
    p_disks = [add(ax.add_patch(Circle((0, 0), scenario.people[j].params.radius,
                                       color=PERSON_COLOURS[j % 3], alpha=0.7)))
               for j in range(n_people)]
    cross = add(ax.plot([], [], "x", color="k", ms=14, mew=3)[0])
    title = add(fig.text(0.28, 0.91, "", ha="center", fontsize=9))
    bars = [add(b) for b in pax.bar(SEGMENT_ANGLES, np.zeros(N_SEGMENTS), width=SEGMENT_WIDTH * 0.9,
                                    color="tab:red", alpha=0.8)]
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in idx:
        x, y, _, yaw = traj.pose[k, :4]
        lo = max(0, k - n_trail)
        drone_line.set_data(traj.pose[lo:k + 1, 0], traj.pose[lo:k + 1, 1])
        for sa, (w_see, w_blind) in zip(SENSOR_ANGLES, wedges):
            c = math.degrees(yaw + sa)
            for w, t1, t2 in ((w_see, c - half, c + half), (w_blind, c + half, c + 90 - half)):
                w.set_center((x, y))
                w.set_theta1(t1)
                w.set_theta2(t2)
        body.set_center((x, y))
        nose.set_data([x, x + 0.3 * math.cos(yaw)], [y, y + 0.3 * math.sin(yaw)])
        for j in range(n_people):
            p_lines[j].set_data(traj.people[lo:k + 1, j, 0], traj.people[lo:k + 1, j, 1])
            p_disks[j].set_center(traj.people[k, j])
        last = traj.crash_point is not None and k == len(traj.t) - 1
        cross.set_data(*(([traj.crash_point[0]], [traj.crash_point[1]]) if last else ([], [])))
        f = int(np.searchsorted(traj.frame_t, traj.t[k], side="right")) - 1
        state = ""
        if has_poc and 0 <= f < len(traj.diagnostics):
            d = traj.diagnostics[f]
            state = d.get("state") or ""
            poc = d.get("smoothed")
            if poc is not None:
                for b, h in zip(bars, np.asarray(poc, float)):
                    b.set_height(h if np.isfinite(h) else 0.0)
        title.set_text(f"{traj.scenario} seed {traj.seed}  t = {traj.t[k]:.1f} s  {state}")
        fig.canvas.restore_region(background)
        for a in dyn:
            fig.draw_artist(a)
        rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        images.append(Image.fromarray(rgb).convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    plt.close(fig)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
