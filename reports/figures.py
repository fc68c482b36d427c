"""The report's figures: matplotlib (Agg), one function per figure type.

Figures are ``matplotlib.figure.Figure`` objects bound to an Agg canvas: pyplot's figure
registry is never used, so nothing is left open (each figure is rendered once to PNG for
the HTML and once to pixels for the PDF, then dropped). The Agg backend is selected here
when pyplot has not been imported yet, so a headless build never needs a display.
"""

from __future__ import annotations

import io
import re
import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter  # noqa: E402

from .fmt import num, quantity_label, unit_label  # noqa: E402

HTML_DPI = 120   # one raster for both media: ~120 dpi at print size
PDF_DPI = HTML_DPI
STYLE = {
    "font.size": 8.5,
    "axes.titlesize": 9,
    "axes.labelsize": 8.5,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "legend.fontsize": 7.5,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "text.parse_math": False,    # user text ('$' in a name) is drawn literally, never mathtext
}
EVENT_STYLE = {"release": ("tab:red", "--"), "motion_start": ("tab:purple", "-."),
               "liftoff": ("black", ":")}
STATION_LABEL = "Station [in]  (nose at low station, left)"


def new_figure(w: float, h: float, layout: str | None = "constrained") -> Figure:
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(w, h), layout=layout)
        FigureCanvasAgg(fig)
    return fig


def legend(ax, *args, **kw):
    """``ax.legend`` only when the axes hold labelled artists (no matplotlib warning)."""
    handles, labels = ax.get_legend_handles_labels()
    if not args and not handles:
        return None
    return ax.legend(*args, **kw)


def fit_ylabel(ax, text: str, fallback: str | None = None) -> None:
    """Set ``text`` as the y label of ``ax``, kept within the axes' height (a longer label
    runs into the neighbouring panels' labels): as it is, else broken before its last word
    (the unit), else at a smaller size, else ``fallback`` (e.g. the unit alone, where a
    legend names the series). The height is the axes' subplot-grid height before the
    layout, a little less than what the constrained layout leaves it."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    room = ax.get_position().height * fig.bbox.height
    head, _, tail = text.rpartition(" ")
    tries = [(text, None)]
    if head:
        tries += [(f"{head}\n{tail}", None), (f"{head}\n{tail}", 7.0), (f"{head}\n{tail}", 6.0)]
    if fallback is not None:
        tries.append((fallback, None))
    for label, size in tries:
        ax.set_ylabel(label, **({} if size is None else {"fontsize": size}))
        if ax.yaxis.label.get_window_extent(renderer).height <= room:
            return


def _axes_formatter(ax, axis="y"):
    """4 significant digits with thousands separators on a value axis, trailing zeros
    dropped (:func:`tick_num`: 500 next to 1,000, never 500.0)."""
    (ax.yaxis if axis == "y" else ax.xaxis).set_major_formatter(FuncFormatter(tick_num))


def _prob_tick(v, _pos=None) -> str:
    """A probability tick on a log axis as plain text (the report draws text with
    mathtext off, so matplotlib's 10^k labels would show as markup): 1, 0.1, 0.001, 1e-4."""
    if not np.isfinite(v) or v <= 0:
        return ""
    return tick_num(v) if v >= 1e-3 else f"1e{int(round(np.log10(v)))}"


def _wrap_title(title: str, width: int, lines: int = 2) -> str:
    """A title on at most ``lines`` lines of about ``width`` characters (broken at spaces;
    the end of a longer one replaced by an ellipsis), so it never runs off the figure."""
    import textwrap

    out = textwrap.wrap(str(title), width, break_long_words=True) or [""]
    if len(out) > lines:
        out = out[:lines]
        out[-1] = out[-1][:max(width - 1, 1)].rstrip() + "…"
    return "\n".join(out)


def _legend_below(fig, axes, ncol: int, fontsize: float | None = None):
    """One legend for ``axes`` (their labelled artists, first label kept), below the axes,
    outside the data (constrained layout makes room); None without labelled artists."""
    handles, labels, seen = [], [], set()
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in seen:
                seen.add(lab)
                handles.append(h)
                labels.append(lab)
    if not handles:
        return None
    kw = {"fontsize": fontsize} if fontsize else {}
    return fig.legend(handles, labels, loc="outside lower center", frameon=False,
                      ncol=min(ncol, len(handles)), **kw)


def render(fig: Figure, html: bool, pdf: bool):
    """``(png bytes or None, RGBA array or None)`` from ONE draw; the figure is emptied
    (:func:`discard`).

    The figure is drawn once at ``HTML_DPI``; the PNG for the HTML and the pixels placed
    in the PDF are the same raster (drawing is the cost, encoding is cheap).
    """
    png = rgba = None
    with matplotlib.rc_context(STYLE):
        fig.set_dpi(HTML_DPI)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba()).copy()
    if html:
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(rgba[..., :3]).save(buf, format="PNG", optimize=False)
        png = buf.getvalue()
    discard(fig)
    return png, (rgba if pdf else None)


def discard(fig: Figure) -> None:
    """Empty a figure that is done with: its Axes removed, then the rest cleared.

    ``Figure.clear`` alone calls ``Axes.clear`` on every Axes first, which rebuilds its
    ticks and spines only to drop them (a tenth of a figure's drawing time); removed
    without it, they go with the figure.
    """
    for ax in tuple(fig.axes):
        fig.delaxes(ax)
    fig.clear()


# -- model ------------------------------------------------------------------------------
def _main_path(elements, nodes) -> list[str]:
    """The main load path: the longest chain (in nodes) of the beam-element graph.

    ``elements`` are ``(a, b)`` node pairs of the beam items, ``nodes`` the nodes with a
    shape value. Found by two breadth-first searches (exact for a tree, the usual case
    for a stick model; for a graph with loops a long shortest path). Returns the node ids
    in path order; nodes off it (branches, engines, slosh or offset masses) are not on it.
    """
    nodes = set(nodes)
    adj: dict[str, list[str]] = {}
    for a, b in elements:
        if a in nodes and b in nodes and a != b:
            adj.setdefault(a, []).append(b)
            adj.setdefault(b, []).append(a)
    if not adj:
        return []

    def bfs(src):
        prev, order = {src: None}, [src]
        for u in order:
            for v in sorted(adj[u]):
                if v not in prev:
                    prev[v] = u
                    order.append(v)
        return order, prev

    best: list[str] = []
    seen: set[str] = set()
    for start in sorted(adj):
        if start in seen:
            continue
        order, _ = bfs(start)
        seen.update(order)
        far, prev = bfs(order[-1])
        path, u = [], far[-1]
        while u is not None:
            path.append(u)
            u = prev[u]
        if len(path) > len(best):
            best = path
    return best


def mode_shapes(models, elements, n_modes: int = 4) -> Figure | None:
    """First flexible mode shapes vs station: main load path as lines, other nodes as dots.

    ``elements``: ``(a, b)`` node pairs of the beam items (shear, moment, axial); the
    line joins only the nodes of the main path (:func:`_main_path`), in path order, so
    branches never draw spikes across the plot. Without elements every node is a dot.
    """
    models = [m for m in models if m.shapes is not None and len(m.shapes)]
    if not models:
        return None
    ncol = 2
    nrow = int(np.ceil(len(models) / ncol))
    with matplotlib.rc_context(STYLE):
        # under each panel a row for its legend: normalised shapes fill the axes, so a
        # legend inside would cover them
        fig = new_figure(7.2, 3.1 * nrow)
        gs = fig.add_gridspec(2 * nrow, ncol, height_ratios=[1.0, 0.17] * nrow)
        axs = np.array([fig.add_subplot(gs[2 * (k // ncol), k % ncol])
                        for k in range(nrow * ncol)])
        laxs = [fig.add_subplot(gs[2 * (k // ncol) + 1, k % ncol])
                for k in range(nrow * ncol)]
        for lax in laxs:
            lax.set_axis_off()
        for ax, lax, m in zip(axs, laxs, models):
            modes = m.modes
            rigid = modes.get("rigid", pd.Series(False, index=modes.index)).astype(bool)
            slosh = modes.get("description", pd.Series("", index=modes.index)).astype(
                str).str.contains("slosh", case=False)
            flex = modes.loc[~rigid & ~slosh, "mode"].tolist()[:n_modes]
            if not flex:
                flex = modes.loc[~rigid, "mode"].tolist()[:n_modes]
            sh = m.shapes
            dof = sh["dof"].mode().iloc[0] if "dof" in sh.columns and len(sh) else None
            if dof is not None:
                sh = sh[sh["dof"] == dof]
            path = _main_path(elements, sh["node"].astype(str).unique())
            on_path = set(path)
            for k, mode in enumerate(flex):
                s = sh[sh["mode"] == mode]
                if not len(s):
                    continue
                v = s["value"].to_numpy(float)
                scale = np.nanmax(np.abs(v)) or 1.0
                nodes = s["node"].astype(str).to_numpy()
                st = dict(zip(nodes, s["station"].astype(float)))
                val = dict(zip(nodes, v / scale))
                color = f"C{k}"
                f = modes.loc[modes["mode"] == mode, "frequency_hz"]
                fr = num(f.iloc[0]) if len(f) else "?"
                label = f"mode {mode}: {fr} Hz"
                pts = [(st[n], val[n]) for n in path if n in st]
                if len(pts) >= 2:
                    px, py = zip(*pts)
                    ax.plot(px, py, "-", lw=1.1, color=color, marker="o", ms=1.8,
                            label=label)
                    label = None
                off = np.array([n not in on_path for n in nodes])
                if off.any():
                    ax.plot(s["station"].to_numpy(float)[off], (v / scale)[off], "o",
                            ms=3.2, mfc="white", mew=0.9, color=color, ls="none",
                            label=label)
            ax.set_title(f"{m.axis} {m.condition} (dof {dof})")
            ax.set_xlabel(STATION_LABEL)
            ax.set_ylabel("φ / max |φ| [-]")
            ax.set_ylim(-1.15, 1.15)
            handles, labels = ax.get_legend_handles_labels()
            if handles:
                lax.legend(handles, labels, loc="upper center", frameon=False,
                           fontsize=6.5, ncol=2)
        for ax in list(axs[len(models):]) + laxs[len(models):]:
            ax.set_visible(False)
    return fig


# -- inputs -----------------------------------------------------------------------------
def _short(name: str, width: int = 34) -> str:
    return name if len(name) <= width else "…" + name[-(width - 1):]


def short_param(name: str, prefix: str = "engines.") -> str:
    """A parameter path without the common ``engines.`` prefix (labels and titles)."""
    return name[len(prefix):] if name.startswith(prefix) and len(name) > len(prefix) \
        else name


def wrap_path(name: str, width: int = 24, lines: int = 2) -> str:
    """A dotted path on at most ``lines`` lines of ``width`` characters, broken at dots."""
    parts = name.split(".")
    out, cur = [], ""
    for k, p in enumerate(parts):
        piece = p + ("." if k < len(parts) - 1 else "")
        if cur and len(cur) + len(piece) > width:
            out.append(cur)
            cur = piece
        else:
            cur += piece
    out.append(cur)
    if len(out) > lines:                         # keep the last lines (the most specific)
        out = out[-lines:]
        out[0] = "…" + out[0]
    return "\n".join(_short(s, width) for s in out)


def tick_num(v, _pos=None) -> str:
    """Axis tick label: :func:`num` with trailing zeros dropped (0.9925, 1, 0.0015)."""
    s = num(v)
    if "." in s and "e" not in s:
        s = s.rstrip("0").rstrip(".")
    return "0" if s in ("-0", "−0") else s


def time_scale(values, unit: str) -> tuple[float, str]:
    """``(factor, unit)`` to show ``values`` in: seconds in ms when every |value| is below
    1 s; angles (the campaign stores radians) in degrees, the unit they are entered in."""
    if str(unit).strip() == "rad":
        return 180.0 / np.pi, "deg"
    v = np.asarray([x for x in values if x is not None], float)
    v = v[np.isfinite(v)]
    if str(unit).strip() == "s" and len(v) and np.max(np.abs(v)) < 1.0:
        return 1e3, "ms"
    return 1.0, unit


def _ckey(v) -> str:
    """A choice value as a comparable key (3 and 3.0 and '3.0' alike)."""
    try:
        return repr(float(v))
    except (TypeError, ValueError):
        return str(v)


MAX_CHOICE_LABELS = 6    # a choice panel with more values labels only a few of them


def input_histograms(manifest: pd.DataFrame, units: dict, declared: dict | None = None,
                     ncol: int = 5) -> Figure | None:
    """Small multiples of the sampled inputs, over their declared distribution.

    ``declared`` (manifest ``mcloads.declared``): continuous parameters get the declared
    pdf scaled to counts (n x bin width x pdf) as a red line, choices the expected counts
    (n x p) as black markers, constants the declared value in the text.
    """
    cols = [c for c in manifest.columns if c != "case_id"]
    if not cols:
        return None
    declared = declared or {}
    nrow = int(np.ceil(len(cols) / ncol))
    row_h = 1.6

    def is_choice(c):
        d = declared.get(c) if isinstance(declared.get(c), dict) else {}
        x = manifest[c]
        return d.get("kind") == "choice" or not pd.api.types.is_numeric_dtype(x) \
            or pd.api.types.is_bool_dtype(x)

    # a bar chart of choices in the last row has slanted tick labels under it: more room
    bottom = 0.42 + (0.3 if any(is_choice(c) for c in cols[(nrow - 1) * ncol:]) else 0.0)
    with matplotlib.rc_context({**STYLE, "font.size": 6.5, "axes.titlesize": 6,
                                "axes.labelsize": 6.2, "xtick.labelsize": 5.8,
                                "ytick.labelsize": 5.8}):
        h = row_h * nrow + 0.3 + bottom - 0.42
        fig = new_figure(7.6, h, layout=None)
        axs = fig.subplots(nrow, ncol, squeeze=False).ravel()
        fig.subplots_adjust(left=0.055, right=0.99, top=1 - 0.34 / h, bottom=bottom / h,
                            wspace=0.42, hspace=1.25)
        for ax, c in zip(axs, cols):
            x = manifest[c]
            d = declared.get(c) if isinstance(declared.get(c), dict) else {}
            kind = d.get("kind")
            unit = units.get(c, "")
            if not is_choice(c):
                v = x.to_numpy(float)
                v = v[np.isfinite(v)]
                dx = np.asarray(d.get("x", []), float) if kind == "continuous" else None
                k, unit = time_scale(list(v) + (list(dx) if dx is not None else []), unit)
                u = unit_label(unit)
                v = v * k
                if len(v) and np.ptp(v) == 0:
                    txt = f"constant\n{num(v[0])} {u}"
                    if kind == "constant" and "value" in d:
                        txt += f"\n(declared {num(float(d['value']) * k)})"
                    ax.text(0.5, 0.5, txt, ha="center", va="center",
                            transform=ax.transAxes, fontsize=6.5)
                    ax.set_xticks([])
                    ax.set_yticks([])
                    ax.grid(False)
                elif len(v):
                    nb = min(30, max(5, int(np.sqrt(len(v)))))
                    _cnt, edges, _p = ax.hist(v, bins=nb, color="C0", alpha=0.75)
                    if dx is not None and len(dx) and len(d.get("pdf", [])) == len(dx):
                        pdf = np.asarray(d["pdf"], float) / k
                        ax.plot(dx * k, len(v) * (edges[1] - edges[0]) * pdf, color="C3",
                                lw=1.0)
                    ax.xaxis.set_major_locator(MaxNLocator(3))
                    ax.xaxis.set_major_formatter(FuncFormatter(tick_num))
                ax.set_xlabel(u)
            else:
                cnt = x.map(_ckey).value_counts()
                labels = {_ckey(a): str(a) for a in x.dropna().unique()}
                keys = [_ckey(a) for a in d.get("choices", [])]
                probs = dict(zip(keys, d.get("probabilities", [])))
                order = keys + sorted(kk for kk in cnt.index if kk not in probs)
                for a in d.get("choices", []):
                    labels.setdefault(_ckey(a), str(a))
                ax.bar(range(len(order)), [int(cnt.get(kk, 0)) for kk in order], color="C1")
                many = len(order) > MAX_CHOICE_LABELS
                if probs:
                    n = int(x.notna().sum())
                    ax.plot([i for i, kk in enumerate(order) if kk in probs],
                            [n * float(probs[kk]) for kk in order if kk in probs], "D",
                            color="k", ms=1.5 if many else 3, ls="none")
                # many choices (a list of soundings): a few labelled, so none overlap
                at = (np.unique(np.linspace(0, len(order) - 1, 3).round().astype(int))
                      if many else np.arange(len(order)))
                ax.set_xticks(at, [_short(labels.get(order[i], order[i]), 10) for i in at],
                              rotation=30, ha="right")
                ax.set_xlabel(f"choice ({len(order)} values)" if many else "choice")
            if len(ax.get_yticks()):
                ax.yaxis.set_major_locator(MaxNLocator(4, integer=True))
            ax.set_title(wrap_path(short_param(c)), loc="left", fontsize=6,
                         linespacing=1.0)
            ax.set_ylabel("cases")
        for ax in axs[len(cols):]:
            ax.set_visible(False)
    return fig


def spearman(manifest: pd.DataFrame) -> pd.DataFrame:
    num_cols = [c for c in manifest.columns if c != "case_id"
                and pd.api.types.is_numeric_dtype(manifest[c])
                and manifest[c].nunique(dropna=True) > 1]
    if len(num_cols) < 2:
        return pd.DataFrame()
    r = manifest[num_cols].rank().to_numpy(float)
    r = np.where(np.isfinite(r), r, np.nanmean(r, axis=0))
    c = np.corrcoef(r, rowvar=False)
    return pd.DataFrame(c, index=num_cols, columns=num_cols)


def correlation_map(corr: pd.DataFrame) -> Figure | None:
    if corr.empty:
        return None
    n = len(corr)
    with matplotlib.rc_context(STYLE):
        size = min(7.4, 2.5 + 0.16 * n)
        fig = new_figure(size + 1.6, size)
        ax = fig.add_subplot()
        im = ax.imshow(corr.to_numpy(), vmin=-1, vmax=1, cmap="RdBu_r")
        labels = [_short(short_param(c), 40) for c in corr.index]
        fs = max(4.5, min(7.5, 300 / max(n, 1) / 3))
        ax.set_xticks(range(n), range(1, n + 1), fontsize=fs)
        ax.set_yticks(range(n), [f"{lab}  {i + 1}" for i, lab in enumerate(labels)],
                      fontsize=fs)
        ax.grid(False)
        if n <= 40:
            for i in range(n):
                for j in range(n):
                    v = corr.iat[i, j]
                    if i != j and abs(v) >= 0.2:
                        ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=4.5,
                                color="white" if abs(v) > 0.6 else "black")
        fig.colorbar(im, ax=ax, shrink=0.6, label="Spearman rank correlation [-]")
        ax.set_xlabel("input number (as on the left)")
    return fig


# -- governing cases ---------------------------------------------------------------------
def _events(ax, events: dict, label: bool):
    for name, (color, ls) in EVENT_STYLE.items():
        t = events.get(name)
        if t is None or not np.isfinite(float(t)):
            continue
        ax.axvline(float(t), color=color, ls=ls, lw=1.0,
                   label=f"{name} {num(t)} s" if label else None)


def history_figure(df: pd.DataFrame, units: dict, events: dict, item: str,
                   title: str, t_peak: float | None = None,
                   xlabel: str = "Time from ignition [s]",
                   level: float | None = None) -> Figure:
    """The load history of ``item``; above it thrust per engine and the launcher force
    when the history holds them (liftoff). ``t_peak`` None: no extreme marked (e.g.
    steady-state extrema); ``level``: the extreme drawn as a horizontal line instead."""
    t = df["t"].to_numpy(float)
    thrust = [c for c in df.columns if c.startswith("thrust:")]
    launcher = "launcher_force" in df.columns
    with matplotlib.rc_context(STYLE):
        if thrust or launcher:
            fig = new_figure(7.2, 4.1)
            ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
            axes = (ax1, ax2, ax3)
            for c in thrust:
                ax1.plot(t, df[c], lw=1.0, label=c.split(":", 1)[1])
            if thrust:
                u = units.get(thrust[0], "lbf")
                fit_ylabel(ax1, f"Thrust {unit_label(u)}")
                legend(ax1, loc="best", ncol=min(len(thrust), 3), frameon=True,
                       framealpha=0.85, edgecolor="none")
            else:
                ax1.text(0.5, 0.5, "thrust not stored", transform=ax1.transAxes,
                         ha="center")
            if launcher:
                ax2.plot(t, df["launcher_force"], color="C3", lw=1.0)
                fit_ylabel(ax2, "Launcher force "
                           f"{unit_label(units.get('launcher_force', 'lbf'))}")
            else:
                ax2.text(0.5, 0.5, "launcher force not stored", transform=ax2.transAxes,
                         ha="center")
            legend_ax = ax2
        else:                                   # flight / ground winds: the load only
            fig = new_figure(7.2, 2.4)
            ax3 = fig.add_subplot()
            axes = (ax3,)
            legend_ax = None
        if item in df.columns:
            ax3.plot(t, df[item], color="C2", lw=1.0, label=item)
            if t_peak is not None and np.isfinite(t_peak):
                k = int(np.argmin(np.abs(t - t_peak)))
                ax3.plot(t[k], df[item].iloc[k], "v", color="k", ms=5,
                         label=f"extreme at {num(t_peak)} s")
            if level is not None and np.isfinite(level):
                ax3.axhline(float(level), color="k", ls=":", lw=1.0,
                            label=f"extreme (steady-state) {num(level)}")
        else:
            ax3.text(0.5, 0.5, f"{item}: history not stored", transform=ax3.transAxes,
                     ha="center")
        unit = unit_label(units.get(item, ""))
        fit_ylabel(ax3, f"{item} {unit}", fallback=f"Load {unit}")  # the legend names it
        ax3.set_xlabel(xlabel)
        for ax in axes:
            _events(ax, events, label=(ax is legend_ax or (legend_ax is None and ax is ax3)))
            _axes_formatter(ax)
        legend(ax3, loc="best", frameon=True, framealpha=0.85, edgecolor="none")
        if legend_ax is not None:
            legend(legend_ax, loc="best", frameon=True, framealpha=0.85, edgecolor="none")
        if len(axes) > 1:
            fig.align_ylabels(list(axes))
        fig.suptitle(title, fontsize=9)
    return fig


def combination_planes(comb: pd.DataFrame, ncol: int = 2) -> Figure | None:
    """T96 App. A per station in the (yaw, pitch) moment plane: STEL point, the ellipse
    centred on it with semi-axes ``mean + dispersed`` per plane, the design point and the
    circle of radius ``total_moment`` about the origin (an arc inside the frame)."""
    need = ("stel_yaw", "stel_pitch", "mean_man_yaw", "mean_man_pitch", "dispersed_yaw",
            "dispersed_pitch", "point_yaw", "point_pitch", "total_moment")
    if comb is None or not len(comb) or any(c not in comb.columns for c in need):
        return None
    n = len(comb)
    ncol = min(ncol, n)
    nrow = int(np.ceil(n / ncol))
    th = np.linspace(0, 2 * np.pi, 361)
    with matplotlib.rc_context(STYLE):
        fig = new_figure(3.6 * ncol, 3.3 * nrow)
        axs = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
        for ax, r in zip(axs, comb.itertuples()):
            cx, cy = float(r.stel_yaw), float(r.stel_pitch)
            ax_ = float(r.mean_man_yaw) + float(r.dispersed_yaw)
            ay_ = float(r.mean_man_pitch) + float(r.dispersed_pitch)
            px, py, mt = float(r.point_yaw), float(r.point_pitch), float(r.total_moment)
            ex, ey = cx + ax_ * np.cos(th), cy + ay_ * np.sin(th)
            ax.plot(ex, ey, color="C0", lw=1.1, label="STEL + (mean + dispersed)")
            ax.plot([cx], [cy], "o", color="C0", ms=4, label="STEL point")
            # the frame: origin, ellipse and design point, with a margin
            xs = np.r_[0.0, ex, px]
            ys = np.r_[0.0, ey, py]
            span = 1.16 * (max(np.ptp(xs), np.ptp(ys)) or 1.0)   # square frame
            mx, my = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
            xlim = (mx - span / 2, mx + span / 2)
            ylim = (my - span / 2, my + span / 2)
            if np.isfinite(mt) and mt > 0:
                ax.plot(mt * np.cos(th), mt * np.sin(th), color="C3", lw=1.0, ls="--",
                        label="|M| = M_T (about the origin)")
            ax.plot([0, px], [0, py], color="0.5", lw=0.7)
            ax.plot([px], [py], "*", color="C3", mfc="gold", ms=10, label="design point")
            ax.plot([0], [0], "+", color="k", ms=6)
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            ax.set_aspect("equal", adjustable="box")
            u = unit_label(getattr(r, "unit", "") or "lbf-in")
            ax.set_xlabel(f"Yaw moment {u}")
            ax.set_ylabel(f"Pitch moment {u}")
            ax.set_title(f"{r.item} (station {num(r.station)} in)\nM_T = {num(mt)} "
                         f"{getattr(r, 'unit', '') or ''}", fontsize=8)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.yaxis.set_major_locator(MaxNLocator(5))
            _axes_formatter(ax)
            _axes_formatter(ax, "x")
        _finish_panels(fig, axs, n, 4, 6.5)
    return fig


# -- extrema ------------------------------------------------------------------------------
def beam_elements(items: pd.DataFrame | None) -> list[tuple[str, str]]:
    """``(a, b)`` node pairs of the beam items (shear, moment, axial) of ``items``."""
    out: list[tuple[str, str]] = []
    if items is None or "element" not in items.columns:
        return out
    it = items
    if "quantity" in it.columns:
        it = it[it["quantity"].isin(("shear", "moment", "axial"))]
    for e in it["element"].dropna().astype(str).unique():
        if "-" in e:
            a, b = e.split("-", 1)
            if (a.strip(), b.strip()) not in out:
                out.append((a.strip(), b.strip()))
    return out


_END_RE = re.compile(r"_([^_\s]+)-([^_\s]+)_at([^_\s:]+)$")


def _item_ends(s: pd.DataFrame) -> pd.Series:
    """Per row of ``s`` the ``(a, b, node)`` of the element end it sits at, else None.

    From the ``element`` ("a-b") and ``node`` columns when present, else from an item
    name ``X_a-b_atN``.
    """
    el = s["element"] if "element" in s.columns else pd.Series(None, index=s.index)
    nd = s["node"] if "node" in s.columns else pd.Series(None, index=s.index)
    out = []
    for item, e, n in zip(s["item"].astype(str), el, nd):
        key = None
        if isinstance(e, str) and "-" in e and pd.notna(n) and str(n).strip() != "":
            a, b = (x.strip() for x in e.split("-", 1))
            n = str(n).strip()
            if n.endswith(".0") and n[:-2].lstrip("-").isdigit():
                n = n[:-2]
            key = (a, b, n)
        else:
            m = _END_RE.search(item)
            if m:
                key = m.groups()
        if key is not None and key[2] not in key[:2]:
            key = None
        out.append(key)
    return pd.Series(out, index=s.index, dtype=object)


def _ends_index(s: pd.DataFrame) -> dict[tuple, list]:
    """``{(frozenset((a, b)), node): row labels}`` of the items of ``s`` at element ends."""
    at: dict[tuple, list] = {}
    for i, k in _item_ends(s).items():
        if k is not None:
            at.setdefault((frozenset(k[:2]), k[2]), []).append(i)
    return at


def _chain_rows(s: pd.DataFrame, at: dict, path: list[str], used: set) -> list[dict]:
    """One row per element end along ``path`` (for each element its first, then its
    second end along the path; items at one end take the worst), the row labels used
    added to ``used``."""
    rows = []
    for u, v in zip(path[:-1], path[1:]):
        for n in (u, v):
            idx = at.get((frozenset((u, v)), n), [])
            if not idx:
                continue
            used.update(idx)
            g = s.loc[idx]
            r = {"station": float(g["station"].astype(float).iloc[0])}
            for c in ("max", "mean_max", "design_max"):
                r[c] = g[c].max()
            for c in ("min", "mean_min", "design_min"):
                r[c] = g[c].min()
            rows.append(r)
    return rows


def _elements_of(s: pd.DataFrame, elements) -> list[tuple[str, str]]:
    if elements is None:
        elements = [(k[0], k[1]) for k in _item_ends(s).dropna().unique()]
    return [(str(a), str(b)) for a, b in elements]


def envelope_split(s: pd.DataFrame, elements=None
                   ) -> tuple[pd.DataFrame | None, pd.DataFrame]:
    """Split the items of ``s`` into the main load path and the rest (branches).

    The main path is :func:`_main_path` of ``elements`` (default: the elements of ``s``).
    Returns ``(line, branch)``: ``line`` one row per element end on the path, in path order
    (for each element on the chain the item at its first, then at its second end along
    the path; duplicates at one end take the worst), ``branch`` the other rows of ``s``.
    ``line`` is None (and ``branch`` all of ``s``) when no chain of at least two stations
    is found, so the caller falls back to the per-station envelope.
    """
    elements = _elements_of(s, elements)
    nodes = {n for e in elements for n in e}
    path = _main_path(elements, nodes) if elements else []
    if len(path) < 2:
        return None, s
    used: set = set()
    rows = _chain_rows(s, _ends_index(s), path, used)
    if len({r["station"] for r in rows}) < 2:
        return None, s
    line = pd.DataFrame(rows)
    if line["station"].iloc[0] > line["station"].iloc[-1]:   # nose (low station) first
        line = line.iloc[::-1].reset_index(drop=True)
    return line, s.drop(index=list(used))


def branch_chains(elements, main: list[str]) -> list[list[str]]:
    """The beam elements off the main path ``main`` as chains of nodes, each drawn as its
    own line: from a node already drawn (a junction) out along the longest way through
    nodes not yet drawn, longest first, until every element is in a chain. A chain never
    passes through a drawn node, so two branches leaving one junction stay two lines."""
    adj: dict[str, set] = {}
    for a, b in elements:
        if a != b:
            adj.setdefault(a, set()).add(b)
            adj.setdefault(b, set()).add(a)
    done = {frozenset(e) for e in zip(main[:-1], main[1:])}
    drawn = set(main)
    todo = {frozenset((a, b)) for a, b in elements if a != b} - done

    def deepest(u, v):   # the longest way from v on (v not drawn), not back through u
        best, stack, seen = [v], [(v, [v])], {u, v}   # each node once: exact on a tree
        while stack:
            x, path = stack.pop()
            if len(path) > len(best):
                best = path
            for w in sorted(adj[x], reverse=True):
                if w not in drawn and w not in seen and frozenset((x, w)) in todo:
                    seen.add(w)
                    stack.append((w, path + [w]))
        return [u] + best

    chains = []
    while todo:
        starts = sorted((u, v) for e in todo for u, v in (tuple(e), tuple(e)[::-1])
                        if u in drawn)
        if starts:
            cands = [[u, v] if v in drawn else deepest(u, v) for u, v in starts]
            chain = max(cands, key=len)          # the first longest (sorted starts)
        else:                                    # a piece not joined to what is drawn
            chain = _main_path([tuple(e) for e in sorted(todo, key=sorted)],
                               {n for e in todo for n in e})
        chains.append(chain)
        todo -= {frozenset(e) for e in zip(chain[:-1], chain[1:])}
        drawn.update(chain)
    return chains


def envelope_branches(s: pd.DataFrame, elements=None, main: list[str] | None = None
                      ) -> tuple[list[pd.DataFrame], pd.DataFrame]:
    """The branch items of ``s`` (:func:`envelope_split`'s second part) as lines along
    :func:`branch_chains` (each with its junction point when the junction has an item of
    the branch element), and the rest (items at no element end: markers)."""
    elements = _elements_of(s, elements)
    if main is None:
        main = _main_path(elements, {n for e in elements for n in e}) if elements else []
    at, used, lines = _ends_index(s), set(), []
    for chain in branch_chains(elements, main):
        rows = _chain_rows(s, at, chain, used)
        if len(rows) >= 2:
            lines.append(pd.DataFrame(rows))
    return lines, s.drop(index=list(used))


def envelope(s: pd.DataFrame, quantity: str, plane: str, unit: str,
             elements=None) -> Figure | None:
    """Max/min envelopes along station.

    The main lines join the items on the main load path (:func:`envelope_split`: the
    longest chain of beam elements, in path order, each element end its own point, so a
    load entering at a node shows as a step); every branch (engine section, thrust
    structure, tanks, spacecraft: :func:`branch_chains`) is a line of its own (max and min
    over cases, from its junction out); items at no element end are grey "x" markers.
    Without a chain: at a station the worst item of the group.
    """
    s = s[np.isfinite(s["station"].astype(float))]
    if not len(s):
        return None
    for c in ("max", "mean_max", "design_max", "min", "mean_min", "design_min"):
        if c not in s.columns:
            s = s.assign(**{c: np.nan})
    elements = _elements_of(s, elements)
    line, branch = envelope_split(s, elements)
    chains, n_main = [], len(s) - len(branch)
    if line is not None:   # the branches as lines of their own, the rest as markers
        chains, branch = envelope_branches(branch, elements)
    if line is None:
        g = s.groupby("station")
        env = pd.DataFrame({
            "max": g["max"].max(), "mean_max": g["mean_max"].max(),
            "design_max": g["design_max"].max(),
            "min": g["min"].min(), "mean_min": g["mean_min"].min(),
            "design_min": g["design_min"].min(),
        }).sort_index()
        x = env.index.to_numpy(float)
        branch = s.head(0)
        what = f"{len(s)} items"
    else:
        env = line
        x = env["station"].to_numpy(float)
        what = (f"{n_main} main-path items, {len(s) - n_main - len(branch)} on "
                f"{len(chains)} branches" + (f", {len(branch)} other" if len(branch) else ""))
    with matplotlib.rc_context(STYLE):
        fig = new_figure(7.2, 3.3)
        ax = fig.add_subplot()
        for side, sign in (("max", "+"), ("min", "−")):
            lab = (lambda txt: f"{txt} ({sign})")
            if np.isfinite(env[f"design_{side}"].astype(float)).any():   # on top
                ax.plot(x, env[f"design_{side}"], color="C3", lw=1.1, zorder=3,
                        label=lab("design bound") if side == "max" else None)
            ax.plot(x, env[side], color="C0", lw=0.6, alpha=0.8, marker=".", ms=3.5,
                    label=lab("max over cases") if side == "max" else None)
            ax.plot(x, env[f"mean_{side}"], color="0.45", lw=1.0, ls="--",
                    label=lab("mean of per-case extreme") if side == "max" else None)
        for k, c in enumerate(chains):   # each branch its own line, max and min
            for side in ("max", "min"):
                ax.plot(c["station"].to_numpy(float), c[side].to_numpy(float), color="C1",
                        lw=0.8, marker=".", ms=2.5, alpha=0.9, gid="branch",
                        label="branch: max/min over cases" if k == 0 and side == "max"
                        else None)
        if len(branch):
            bx = branch["station"].to_numpy(float)
            by = np.concatenate([branch["max"].to_numpy(float),
                                 branch["min"].to_numpy(float)])
            bx = np.concatenate([bx, bx])
            ok = np.isfinite(by)
            if ok.any():
                ax.plot(bx[ok], by[ok], ls="none", marker="x", ms=3.0, mew=0.7,
                        color="0.55", alpha=0.9, zorder=1.5, label="other items")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel(STATION_LABEL)
        ax.set_ylabel(f"{quantity_label(quantity)} {unit_label(unit)}")
        ax.set_title(f"{quantity_label(quantity)}, {plane} plane: max (upper) and min "
                     f"(lower) envelopes\n{what}")
        handles, labels = ax.get_legend_handles_labels()
        labels = [lb.replace(" (+)", "") for lb in labels]
        if handles:      # below the axes: an envelope fills its axes, "best" covers data
            fig.legend(handles, labels, loc="outside lower center", frameon=False,
                       ncol=min(len(handles), 5))
        _axes_formatter(ax)
    return fig


# -- statistics -----------------------------------------------------------------------------
def _norm_ppf(p):
    from statistics import NormalDist
    nd = NormalDist()
    return np.array([nd.inv_cdf(float(q)) for q in p])


FIT_PARAM_NAMES = {"normal": ("mu", "sigma"), "lognormal": ("mu_log", "sigma_log"),
                   "gumbel": ("loc", "scale"), "gev": ("loc", "scale", "xi"),
                   "weibull": ("c", "loc", "scale")}
"""Parameter columns ``<family>_<param>_<side>`` of statistics.parquet (fits.PARAM_NAMES)."""


def fit_distribution(family: str, params: dict):
    """The scipy frozen distribution of a fits.py parameter set, or None.

    normal ``norm(mu, sigma)``; lognormal ``lognorm(s=sigma_log, scale=exp(mu_log))``;
    gumbel ``gumbel_r(loc, scale)``; gev ``genextreme(c=-xi, loc, scale)`` (fits.py's xi is
    the climate-literature shape, scipy's c = -xi); weibull ``weibull_min(c, loc, scale)``.
    """
    names = FIT_PARAM_NAMES.get(family)
    if names is None:
        return None
    try:
        th = [float(params[k]) for k in names]
    except (KeyError, TypeError, ValueError):
        return None
    if not all(np.isfinite(th)):
        return None
    from scipy import stats
    if family == "normal":
        return stats.norm(loc=th[0], scale=th[1]) if th[1] > 0 else None
    if family == "lognormal":
        return stats.lognorm(s=th[1], scale=np.exp(th[0])) if th[1] > 0 else None
    if family == "gumbel":
        return stats.gumbel_r(loc=th[0], scale=th[1]) if th[1] > 0 else None
    if family == "gev":
        return stats.genextreme(-th[2], loc=th[0], scale=th[1]) if th[1] > 0 else None
    return stats.weibull_min(th[0], loc=th[1], scale=th[2]) if th[2] > 0 else None


def chosen_fit_distribution(row: pd.Series, side: str):
    """``(family, frozen scipy law)`` of the chosen fit of ``side``, or None where the
    parameter columns are missing (statistics.parquet written before they were stored) or
    NaN. Side min: the law of the NEGATED minima -x (as fitted); the minima's pdf is f(-x).
    """
    fam = str(row.get(f"fit_{side}") or "").strip()
    names = FIT_PARAM_NAMES.get(fam)
    if names is None:
        return None
    dist = fit_distribution(fam, {k: row.get(f"{fam}_{k}_{side}") for k in names})
    return None if dist is None else (fam, dist)


def item_statistics(values: np.ndarray, row: pd.Series, side: str, unit: str,
                    conv: pd.DataFrame | None) -> Figure:
    """Histogram + the chosen fit's pdf (normal pdf of mean and std where the fit parameters
    are missing), normal probability plot, convergence of the bound."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    mean, std = float(row.get(f"mean_{side}", np.nan)), float(row.get(f"std_{side}", np.nan))
    design = float(row.get(f"design_{side}", np.nan))
    u = unit_label(unit)
    with matplotlib.rc_context(STYLE):
        fig = new_figure(7.4, 2.95)
        ax1, ax2, ax3 = fig.subplots(1, 3)
        # x in engineering steps (x 10^3k in the label) so few, short ticks fit
        ref = np.nanmax(np.abs(np.r_[v, design] if len(v) else [design, 1.0]))
        e3 = 3 * int(np.floor(np.log10(ref) / 3)) if np.isfinite(ref) and ref > 0 else 0
        e3 = e3 if abs(e3) >= 3 else 0
        sc = 10.0 ** e3
        bw = 1.0
        if len(v):
            nb = min(40, max(6, int(np.sqrt(len(v)))))
            _c, edges, _p = ax1.hist(v / sc, bins=nb, color="C0", alpha=0.7,
                                     label=f"{len(v)} cases")
            bw = float(edges[1] - edges[0]) * sc
        chosen = chosen_fit_distribution(row, side)
        if chosen is not None:
            fam, dist = chosen
            sgn = 1.0 if side == "max" else -1.0   # side min: law of -x, pdf f(-x)
            with np.errstate(all="ignore"):
                a, b = sorted(sgn * np.array([dist.ppf(1e-4), dist.ppf(1 - 1e-4)], float))
            if len(v):
                span = float(np.ptp(v)) or max(abs(float(v[0])), 1.0)
                a = max(a, v.min() - span) if np.isfinite(a) else v.min() - 0.1 * span
                b = min(b, v.max() + span) if np.isfinite(b) else v.max() + 0.1 * span
                a, b = min(a, v.min()), max(b, v.max())
            xs = np.linspace(a, b, 400)
            with np.errstate(all="ignore"):
                pdf = dist.pdf(sgn * xs)
            pdf = np.where(np.isfinite(pdf), pdf, np.nan)
            ax1.plot(xs / sc, max(len(v), 1) * bw * pdf, color="C3", lw=1.2,
                     label=f"{fam} pdf (chosen fit)")
        elif np.isfinite(mean) and np.isfinite(std) and std > 0:
            lo = min(v.min() if len(v) else mean, mean - 4 * std)
            hi = max(v.max() if len(v) else mean, mean + 4 * std)
            xs = np.linspace(lo, hi, 200)
            pdf = np.exp(-0.5 * ((xs - mean) / std) ** 2) / (std * np.sqrt(2 * np.pi))
            ax1.plot(xs / sc, max(len(v), 1) * bw * pdf, color="C3", lw=1.2,
                     label="normal pdf (mean, std)")
        if np.isfinite(design):
            meth = str(row.get(f"design_method_{side}") or "").strip()
            ax1.axvline(design / sc, color="C3", ls="--", lw=1.0,
                        label="design bound" + (f" ({meth})" if meth else ""))
        fit = str(row.get(f"fit_{side}") or "").strip()
        q = row.get(f"{fit}_quantile_{side}") if fit else None
        try:
            q = float(q)
        except (TypeError, ValueError):
            q = float("nan")
        span = float(np.ptp(v)) if len(v) else 0.0
        if np.isfinite(q) and len(v) and v.min() - span <= q <= v.max() + span:
            ax1.axvline(q / sc, color="C4", ls=":", lw=1.0, label=f"{fit} fit P-quantile")
        scale_txt = f" ×1e{e3}" if e3 else ""
        ax1.set_xlabel(f"per-case {side} {u}{scale_txt}")
        ax1.set_ylabel("cases")
        ax1.xaxis.set_major_locator(MaxNLocator(3))
        ax1.xaxis.set_major_formatter(FuncFormatter(tick_num))
        ax1.yaxis.set_major_locator(MaxNLocator(4, integer=True))
        ax1.set_title("histogram")
        if len(v) >= 3:
            xs = np.sort(v)
            n = len(xs)
            p = (np.arange(1, n + 1) - 0.375) / (n + 0.25)      # Blom positions
            z = _norm_ppf(p)
            ax2.plot(z, xs, ".", ms=3, color="C0")
            if np.isfinite(std) and std > 0:
                ax2.plot(z, mean + std * z, color="C3", lw=1.0)
        ax2.set_xlabel("standard normal quantile [-]")
        ax2.set_ylabel(f"ordered {side} {u}")
        ax2.set_title("normal probability plot")
        _axes_formatter(ax2)
        if conv is not None and len(conv):
            for k, (stat, grp) in enumerate(conv.groupby("statistic", sort=False)):
                if stat not in ("mean", "normal_bound", "os_bound"):
                    continue
                grp = grp.sort_values("n")
                if not np.isfinite(grp["value"]).any():
                    continue
                c = {"mean": "0.4", "normal_bound": "C3", "os_bound": "C2"}[stat]
                ax3.plot(grp["n"], grp["value"], color=c, lw=1.0, marker=".",
                         label=f"convergence: {stat}")
                ax3.fill_between(grp["n"], grp["lo"], grp["hi"], color=c, alpha=0.15,
                                 lw=0)
        else:
            ax3.text(0.5, 0.5, "convergence not available", transform=ax3.transAxes,
                     ha="center")
        ax3.set_xlabel("cases n [-]")
        ax3.set_ylabel(f"statistic {u}")
        ax3.set_title("convergence")
        _axes_formatter(ax3)
        _legend_below(fig, (ax1, ax3), 4, 6.5)   # histograms and bands fill their axes
    return fig


def ellipse(row: pd.Series, x: np.ndarray, y: np.ndarray) -> Figure:
    with matplotlib.rc_context(STYLE):
        fig = new_figure(4.2, 3.85)
        ax = fig.add_subplot()
        ax.plot(x, y, ".", ms=3, color="C0", alpha=0.6, label=f"cases ({len(x)})")
        mean = np.array([row["mean_x"], row["mean_y"]], float)
        cov = np.array([[row["cov_xx"], row["cov_xy"]], [row["cov_xy"], row["cov_yy"]]],
                       float)
        if np.all(np.isfinite(cov)) and np.isfinite(row["radius"]):
            try:
                L = np.linalg.cholesky(cov)
                th = np.linspace(0, 2 * np.pi, 181)
                pts = mean[:, None] + float(row["radius"]) * L @ np.vstack([np.cos(th),
                                                                            np.sin(th)])
                ax.add_patch(Polygon(pts.T, closed=True, fill=False, color="C3", lw=1.2,
                                     label=f"P = {num(row['probability'])} ellipse"))
            except np.linalg.LinAlgError:
                pass
        marks = {"xpos": "^", "xneg": "v", "ypos": ">", "yneg": "<", "maxres": "*"}
        labels: dict = {}  # design points that coincide share one label ("ypos = maxres")
        r = float(row.get("radius", 3.0) or 3.0)
        tol = (0.03 * r * np.sqrt(abs(float(row.get("cov_xx", 0.0) or 0.0))),
               0.03 * r * np.sqrt(abs(float(row.get("cov_yy", 0.0) or 0.0))))
        for k, mk in marks.items():
            px, py = row.get(f"{k}_x"), row.get(f"{k}_y")
            if px is not None and np.isfinite(px) and np.isfinite(py):
                ax.plot(px, py, mk, color="k", ms=6 if k != "maxres" else 9,
                        mfc="white" if k != "maxres" else "gold")
                key = next((q for q in labels if abs(q[0] - px) <= tol[0]
                            and abs(q[1] - py) <= tol[1]), (px, py))
                labels.setdefault(key, []).append(k)
        for (px, py), names in labels.items():
            ax.annotate(" = ".join(names), (px, py), textcoords="offset points",
                        xytext=(4, 4), fontsize=6.5)
        ax.set_xlabel(f"{row['item_x']} {row['side']} {unit_label(row.get('unit_x'))}")
        ax.set_ylabel(f"{row['item_y']} {row['side']} {unit_label(row.get('unit_y'))}")
        ax.set_title(f"side: {row['side']}")
        _legend_below(fig, (ax,), 2, 6.5)        # the ellipse spans the axes
        _axes_formatter(ax)
        _axes_formatter(ax, "x")
        ax.xaxis.set_major_locator(MaxNLocator(4))
    return fig


# -- interfaces ---------------------------------------------------------------------------
def _finish_panels(fig, axs, n_used: int, legend_cols: int, fontsize: float,
                   union: bool = False) -> None:
    """Hide the unused axes of a small-multiple grid; one legend below, outside the data:
    the first panel's entries (``union``: every panel's, once each)."""
    for ax in axs[n_used:]:
        ax.set_visible(False)
    handles, labels = axs[0].get_legend_handles_labels()
    if union:
        seen = dict(zip(labels, handles))
        for ax in axs[1:n_used]:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(lab, h)
        labels, handles = list(seen), list(seen.values())
    if handles:   # a narrow figure (one panel) stacks the legend in fewer columns
        fits = max(1, int(fig.get_figwidth() / 2.0))
        fig.legend(handles, labels, loc="outside lower center",
                   ncol=min(legend_cols, fits), frameon=False, fontsize=fontsize)


def _panel_grid(n_panels: int, ncol: int, width: float, height: float, pad: float):
    """A figure of ``n_panels`` small multiples, at most ``ncol`` per row, each
    ``width`` x ``height`` in (``pad`` in for the figure title); (figure, flat axes)."""
    ncol = min(ncol, n_panels)
    nrow = int(np.ceil(n_panels / ncol))
    fig = new_figure(width * ncol, height * nrow + pad)
    return fig, np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()


CONVERGENCE_BASIS = {"small-n": "C1", "fitted": "C0", "order-statistic": "C2",
                     "observed-extreme": "C7", "component": "C4"}
"""Colour of each design basis in :func:`design_convergence` (band in the same colour): one
per basis the design rule gives a value with (``component``: a resultant raised to its
components' design values)."""


def _runs(labels) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of equal consecutive labels."""
    cuts = [0] + [k for k in range(1, len(labels)) if labels[k] != labels[k - 1]] + [len(labels)]
    return list(zip(cuts[:-1], cuts[1:]))


def design_convergence(panels, ncol: int = 3) -> Figure | None:
    """Small multiples of the design value against N with its band (one interface).

    ``panels``: list of ``(title, unit, frame)``, frame with columns n, value, lo, hi and
    optionally basis (convergence.parquet rows of statistic 'design'): each run of
    prefixes with one basis is its own line and band (:data:`CONVERGENCE_BASIS`), so a
    change of rule is not drawn as a slope. None when no panel has points.
    """
    panels = [(t, u, c.sort_values("n", kind="mergesort")) for t, u, c in panels
              if c is not None and len(c) and np.isfinite(
                  pd.to_numeric(c["value"], errors="coerce")).any()]
    if not panels:
        return None
    with matplotlib.rc_context(STYLE):
        fig, axs = _panel_grid(len(panels), ncol, 3.5, 2.5, 0.4)
        for ax, (title, unit, c) in zip(axs, panels):
            n = pd.to_numeric(c["n"], errors="coerce").to_numpy(float)
            v = pd.to_numeric(c["value"], errors="coerce").to_numpy(float)
            lo = pd.to_numeric(c.get("lo", pd.Series(np.nan, index=c.index)),
                               errors="coerce").to_numpy(float)
            hi = pd.to_numeric(c.get("hi", pd.Series(np.nan, index=c.index)),
                               errors="coerce").to_numpy(float)
            basis = (c["basis"].fillna("").astype(str).to_numpy() if "basis" in c.columns
                     else np.full(len(c), "", dtype=object))
            # one line per run of prefixes under one part of the design rule: a change of
            # rule (small-n -> fitted -> order statistic) is a step, not a trend to draw
            for k0, k1 in _runs(basis):
                b = str(basis[k0])
                color = CONVERGENCE_BASIS.get(b, "C0")
                sl = slice(k0, k1)
                ok = np.isfinite(lo[sl]) & np.isfinite(hi[sl])
                if ok.sum() == 1:       # a band of one prefix: its interval as a bar
                    ax.vlines(n[sl][ok], lo[sl][ok], hi[sl][ok], color=color, alpha=0.35,
                              lw=4)
                elif ok.any():
                    ax.fill_between(n[sl][ok], lo[sl][ok], hi[sl][ok], color=color,
                                    alpha=0.2, lw=0)
                ax.plot(n[sl], v[sl], "-o", color=color, ms=2.5, lw=1.0,
                        label=f"design value ({b})" if b else "design value")
            ax.set_title(_wrap_title(title, 36), fontsize=8)
            ax.set_xlabel("Number of cases N [-]")
            ax.set_ylabel(f"Design value {unit_label(unit)}")
            ax.yaxis.set_major_locator(MaxNLocator(5))
            _axes_formatter(ax)
        _finish_panels(fig, axs, len(panels), 4, 7, union=True)
    return fig


def exceedance(panels, p: float, ncol: int = 2) -> Figure | None:
    """Small multiples of the empirical exceedance probability of per-case extremes (one
    interface), log scale, with the chosen fit's exceedance curve, the design value and the
    target exceedance 1 - ``p``.

    ``panels``: list of ``(title, unit, values, row, side)``: the per-case extremes of one
    side (``max``: P[X > x]; ``min``: P[X < x], the load's own sign), the statistics row
    (fit parameters, ``design_<side>``). Plotting positions (i - 0.5) / n (Hazen). None
    when no panel has 3 finite values.
    """
    panels = [(t, u, np.sort(np.asarray(v, float)[np.isfinite(np.asarray(v, float))]), r, sd)
              for t, u, v, r, sd in panels]
    panels = [x for x in panels if x[2].size >= 3]
    if not panels:
        return None
    q = 1.0 - float(p)
    with matplotlib.rc_context(STYLE):
        fig, axs = _panel_grid(len(panels), ncol, 3.6, 2.6, 0.4)
        for ax, (title, unit, v, row, side) in zip(axs, panels):
            n = v.size
            x = v[::-1] if side == "max" else v        # most extreme first
            pe = (np.arange(1, n + 1) - 0.5) / n
            ax.semilogy(x, pe, ".", ms=3, color="C0", label="cases (Hazen positions)")
            design = float(row.get(f"design_{side}", np.nan))
            lo_p = min(q / 3.0, 0.5 / n)
            chosen = chosen_fit_distribution(row, side)
            if chosen is not None:
                fam, dist = chosen
                sgn = 1.0 if side == "max" else -1.0   # side min: the law of -x
                ends = [v.min(), v.max()] + ([design] if np.isfinite(design) else [])
                span = float(np.ptp(ends)) or max(abs(v[0]), 1.0)
                xs = np.linspace(min(ends) - 0.1 * span, max(ends) + 0.1 * span, 300)
                with np.errstate(all="ignore"):
                    sf = dist.sf(sgn * xs)
                keep = np.isfinite(sf) & (sf > lo_p / 10) & (sf < 1.0)
                if keep.any():
                    ax.semilogy(xs[keep], sf[keep], color="C3", lw=1.1,
                                label="chosen fit (statistics.parquet)")
            ax.axhline(q, color="0.4", ls=":", lw=0.9, label=f"target exceedance {q:.3g}")
            if np.isfinite(design):
                ax.axvline(design, color="C3", ls="--", lw=1.0, label="design value")
            ax.set_ylim(lo_p, 1.0)
            ax.yaxis.set_major_formatter(FuncFormatter(_prob_tick))
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.set_title(_wrap_title(title, 36), fontsize=8)
            ax.set_xlabel(f"per-case {side} {unit_label(unit)}")
            ax.set_ylabel("P[X > x]" if side == "max" else "P[X < x]")
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.xaxis.set_major_formatter(FuncFormatter(tick_num))
        _finish_panels(fig, axs, len(panels), 4, 7)
    return fig


def _envelope_xy(env: pd.DataFrame, cx: str, cy: str):
    x = pd.to_numeric(env[cx], errors="coerce").to_numpy(float)
    y = pd.to_numeric(env[cy], errors="coerce").to_numpy(float)
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


def _envelope_axes(ax, e: pd.DataFrame, title: str):
    unit = str(e["unit"].iloc[0]) if "unit" in e.columns else ""
    x, y = _envelope_xy(e, "point_x", "point_y")
    ax.plot(np.r_[x, x[0]], np.r_[y, y[0]], color="C3", lw=1.4, label="design envelope")
    if {"observed_point_x", "observed_point_y"} <= set(e.columns):
        ox, oy = _envelope_xy(e, "observed_point_x", "observed_point_y")
        if len(ox) >= 3:
            ax.plot(np.r_[ox, ox[0]], np.r_[oy, oy[0]], color="C0", lw=1.0, ls="--",
                    label="observed envelope (max over cases)")
    ax.plot([0], [0], "+", color="k", ms=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"Pitch component (0 deg) {unit_label(unit)}")
    ax.set_ylabel(f"Yaw component (90 deg) {unit_label(unit)}")
    ax.set_title(_wrap_title(title, 40), fontsize=8)
    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.yaxis.set_major_locator(MaxNLocator(5))
    _axes_formatter(ax)
    _axes_formatter(ax, "x")


def design_envelopes(panels, ncol: int = 2) -> Figure | None:
    """Time-consistent bivariate design envelopes (envelopes.parquet), one panel per base:
    the design polygon (point_x, point_y in order of direction) and the observed envelope
    (observed_point_x, observed_point_y), both closed. ``panels``: ``[(title, frame)]``."""
    need = ("direction_deg", "point_x", "point_y")
    ok = []
    for title, e in panels:
        if e is None or not len(e) or any(c not in e.columns for c in need):
            continue
        e = e.sort_values("direction_deg", kind="mergesort")
        if len(_envelope_xy(e, "point_x", "point_y")[0]) >= 3:
            ok.append((title, e))
    if not ok:
        return None
    with matplotlib.rc_context(STYLE):
        fig, axs = _panel_grid(len(ok), ncol, 3.9, 3.7, 0.3)
        for ax, (title, e) in zip(axs, ok):
            _envelope_axes(ax, e, title)
        _finish_panels(fig, axs, len(ok), 2, 7)
    return fig


def design_envelope(env: pd.DataFrame, title: str) -> Figure | None:
    """One base's design envelope (see :func:`design_envelopes`)."""
    return design_envelopes([(title, env)], ncol=1)
