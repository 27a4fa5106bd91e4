"""HRM output: the pressure traces as CSV, the space-time map (Clouse plot) and stacked traces as PNG.

CSV layout (the same as ``colontwin.recorder``): header ``t,p_1,...,p_n``; one row per time, t in s, p in kPa.
The map draws z (cm, proximal at the top, as clinical HRM displays the catheter) against t (s) with the clinical
blue-green-yellow-red-purple scale; the colour bar is in kPa with mmHg alongside (1 kPa = 7.50062 mmHg). Fitted
propagation lines (``colontwin.manometry.metrics.event_lines``) can be drawn on it in black; ``plot_hrm_grid`` lays
out several maps (common scales, difference maps).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

KPA_TO_MMHG = 7.50062

#: The clinical HRM colour scale (ManoView/Clouse-style): low pressure blue, through green and yellow, to red and
#: purple for the highest pressures.
HRM_COLOURS = ["#00004d", "#0000ff", "#00a0ff", "#00e0a0", "#40ff00", "#ffff00", "#ff9900", "#ff0000", "#a00060",
               "#6a006a"]


def hrm_colormap():
    """The clinical-style HRM colour map (matplotlib ``LinearSegmentedColormap``)."""
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list("hrm", HRM_COLOURS, N=256)


class HRMWriter:
    """Streams ``t,p_1..p_n`` rows to ``path`` (line-buffered, so a crash keeps every row written)."""

    def __init__(self, path: str | Path, n_sensors: int):
        self.path = Path(path)
        self.n = int(n_sensors)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "w", buffering=1)
        self._f.write("t," + ",".join(f"p_{k + 1}" for k in range(self.n)) + "\n")

    def write(self, t: float, p: np.ndarray) -> None:
        p = np.asarray(p, dtype=float).ravel()
        if p.size != self.n:
            raise ValueError(f"expected {self.n} sensor pressures, got {p.size}")
        self._f.write(f"{t:.6g}," + ",".join(f"{v:.6g}" for v in p) + "\n")

    def close(self) -> None:
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_hrm_csv(path: str | Path, t: np.ndarray, p: np.ndarray) -> None:
    """Write times ``t`` (s, (n_t,)) and pressures ``p`` (kPa, (n_t, n_sensors)) in the HRM CSV layout."""
    t, p = np.asarray(t, dtype=float), np.atleast_2d(np.asarray(p, dtype=float))
    with HRMWriter(path, p.shape[1]) as w:
        for tk, pk in zip(t, p):
            w.write(tk, pk)


def read_hrm_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(t (s), p (kPa, (n_t, n_sensors))) from an HRM CSV."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:]


def _prepare(t, z, p):
    t, z, p = np.asarray(t, dtype=float), np.asarray(z, dtype=float), np.atleast_2d(np.asarray(p, dtype=float))
    if p.shape != (t.size, z.size):
        raise ValueError(f"p must have shape (len(t), len(z)) = {(t.size, z.size)}, got {p.shape}")
    return t, z, p


def _draw_map(fig, ax, t, z, p, vmin, vmax, title=None, lines=None, cmap=None, label=None, mmhg=True):
    """One space-time map on ``ax`` with a kPa colour bar and an mmHg axis beside it; ``lines``: propagation lines
    ((t_a, t_b), (z_a, z_b)) drawn black on top (the paper's slope lines). ``cmap`` (default the HRM scale) and the
    colour-bar ``label`` serve difference maps."""
    lo = float(min(0.0, np.nanmin(p))) if vmin is None else float(vmin)
    hi = float(max(np.nanmax(p), lo + 1e-3)) if vmax is None else float(vmax)
    im = ax.pcolormesh(t, z, p.T, cmap=hrm_colormap() if cmap is None else cmap, vmin=lo, vmax=hi,
                       shading="gouraud" if t.size > 1 else "auto")
    for (ta, tb), (za, zb) in lines or ():
        ax.plot([ta, tb], [za, zb], color="k", lw=1.6, solid_capstyle="round")
    ax.set_xlim(t.min(), t.max())
    ax.set_ylim(z.max(), z.min())
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position along the colon z (cm), proximal at the top")
    cb = fig.colorbar(im, ax=ax, pad=0.12 if mmhg else 0.03)
    cb.set_label(label or "intraluminal pressure (kPa)")
    if mmhg:
        cb2 = cb.ax.secondary_yaxis("left", functions=(lambda v: v * KPA_TO_MMHG, lambda v: v / KPA_TO_MMHG))
        cb2.set_ylabel("mmHg")
    if title:
        ax.set_title(title)


def plot_hrm(path: str | Path, t, z, p, title: str | None = None, vmin: float | None = None,
             vmax: float | None = None, lines=None) -> Path:
    """Space-time pressure map: z (cm, proximal on top) vs t (s), colour = p (kPa). ``lines``: fitted propagation
    lines ((t_a, t_b), (z_a, z_b)) drawn black (e.g. ``colontwin.manometry.metrics.event_lines``). Returns the
    PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, z, p = _prepare(t, z, p)
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=120)
    _draw_map(fig, ax, t, z, p, vmin, vmax, lines=lines)
    return _save(fig, ax, path, title)


def plot_hrm_pair(path: str | Path, t, z, maps: dict[str, np.ndarray], title: str | None = None,
                  scales: list[dict] | None = None) -> Path:
    """Maps side by side, one per entry of ``maps`` (label -> p (len(t), len(z)), kPa), each on its own colour
    scale (e.g. the catheter reading beside the Lame estimate of the wall; ``scales``: their vmin/vmax, default
    each map's range). Returns the PNG path."""
    scales = [{}] * len(maps) if scales is None else scales
    return plot_hrm_grid(path, [[{"t": t, "z": z, "p": p, "title": label, **sc}
                                 for (label, p), sc in zip(maps.items(), scales)]], title,
                         panel_size=(8, 4.5), dpi=110)


def plot_hrm_grid(path: str | Path, rows: list[list[dict | None]], title: str | None = None,
                  panel_size: tuple[float, float] = (7.0, 3.8), dpi: int = 100) -> Path:
    """A grid of maps: ``rows`` of panels, each a dict with ``t`` (s), ``z`` (cm), ``p`` (kPa) and optionally
    ``title``, ``vmin``, ``vmax`` (a common scale: give all panels the same), ``lines``, ``cmap`` and ``label``
    (e.g. ``"RdBu_r"`` and "difference (kPa)" for difference maps, then without the mmHg axis unless ``mmhg``), or
    None for an empty cell. Returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_rows, n_cols = len(rows), max(len(r) for r in rows)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(panel_size[0] * n_cols, panel_size[1] * n_rows), dpi=dpi,
                             squeeze=False)
    for i in range(n_rows):
        for j in range(n_cols):
            panel = rows[i][j] if j < len(rows[i]) else None
            if panel is None:
                axes[i, j].set_axis_off()
                continue
            t, z, p = _prepare(panel["t"], panel["z"], panel["p"])
            cmap = panel.get("cmap")
            _draw_map(fig, axes[i, j], t, z, p, panel.get("vmin"), panel.get("vmax"), panel.get("title"),
                      panel.get("lines"), cmap, panel.get("label"), panel.get("mmhg", cmap is None))
    if title:
        fig.suptitle(title)
    return _save(fig, None, path, None)


def _save(fig, ax, path: str | Path, title: str | None) -> Path:
    """Title on ``ax`` (if any), tight layout, write ``path``, close the figure."""
    import matplotlib.pyplot as plt

    if title and ax is not None:
        ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_traces(path: str | Path, t, z, p, title: str | None = None, offset: float | None = None) -> Path:
    """Stacked pressure traces, one per sensor, offset vertically (proximal on top), labelled by z (cm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, z, p = _prepare(t, z, p)
    span = float(np.nanmax(p) - np.nanmin(p)) if p.size else 1.0
    off = offset if offset is not None else max(span, 1e-3) * 0.8
    n = z.size
    fig, ax = plt.subplots(figsize=(8, max(4.0, 0.22 * n + 1.5)), dpi=120)
    for k in range(n):
        base = (n - 1 - k) * off
        ax.plot(t, p[:, k] + base, lw=0.8, color="k")
        ax.axhline(base, lw=0.3, color="0.7")
    step = max(1, n // 12)
    ax.set_yticks([(n - 1 - k) * off for k in range(0, n, step)])
    ax.set_yticklabels([f"{z[k]:.1f}" for k in range(0, n, step)])
    ax.set_ylabel("sensor position z (cm); traces offset by %.3g kPa" % off)
    ax.set_xlabel("time (s)")
    return _save(fig, ax, path, title)
