"""Figures and notebook views: :func:`plot` (a Run's or several runs' velocity and current, like
the ``amfc run --plot`` SVG) and :class:`DesignReport` (the AMFC design report with an HTML
table). matplotlib is the optional extra ``amfc[plot]``; it is imported only when a figure is
made."""

import html
from typing import TYPE_CHECKING, Any, Dict, Iterable, List, Mapping, Union

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from amfc._amfc import Run

# The colours of the command line's SVG (amfc-plot's run figure), as matplotlib RGB tuples.
_COMMAND = (110 / 255, 110 / 255, 110 / 255)
_LIMIT = (127 / 255, 127 / 255, 127 / 255)
_GRID = (242 / 255, 242 / 255, 242 / 255)
_CONTROLLER_COLOURS = {
    "model": (0, 0, 0),
    "amfc": (31, 119, 180),
    "hgmfc": (148, 103, 189),
    "pid": (214, 39, 40),
    "open_loop": (44, 160, 44),
}
# A user's own controllers, in turn (the SVG's palette after the built-in ones).
_OTHER_COLOURS = [(255, 127, 14), (140, 86, 75), (23, 190, 207), (188, 189, 34)]


def _rgb(c: Any) -> Any:
    return tuple(x / 255 for x in c)


def _figure_class() -> Any:
    try:
        from matplotlib.figure import Figure
    except ImportError as e:
        raise ImportError(
            "amfc.plot and Run.plot need matplotlib: pip install amfc[plot] "
            "(or pip install matplotlib)"
        ) from e
    return Figure


def plot(runs: Union["Run", Iterable["Run"], Mapping[str, "Run"]]) -> "Figure":
    """Plots runs of one scenario as the command line's ``amfc run --plot`` does.

    The upper panel has the piston velocity of each run over time (ms), the command r (dashed)
    and the reference model's response (the model's own run, or the v_m the first run
    carries); the lower panel has each controller's valve current with the plus and minus
    current-limit lines (dashed). The colours are the SVG's: the model black, amfc blue, pid
    red, hgmfc purple, open_loop green; a user's own controller takes the next free colour.

    Parameters
    ----------
    runs : Run, or list or dict of Run
        The runs to draw (a dict's values), e.g. ``{c: amfc.simulate(s, c) for c in
        s.controllers}``.

    Returns
    -------
    matplotlib.figure.Figure
        A new figure with two axes (velocity, current), not attached to pyplot: show it in a
        notebook as a cell's value, or save it with ``fig.savefig("run.png")``.

    Raises
    ------
    ImportError
        When matplotlib is not installed: ``pip install amfc[plot]``.
    ValueError
        When there is no run.

    Examples
    --------
    >>> import amfc
    >>> s = amfc.Scenario.paper("fig4a")
    >>> fig = amfc.plot([amfc.simulate(s, c) for c in ("model", "pid")])
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['v (m/s)', 'i (mA)']
    >>> [line.get_label() for line in fig.axes[0].get_lines()]
    ['command r', 'model', 'pid']
    """
    from amfc._amfc import Run

    if isinstance(runs, Run):
        items: List[Run] = [runs]
    elif isinstance(runs, Mapping):
        items = list(runs.values())
    else:
        items = list(runs)
    if not items:
        raise ValueError("amfc.plot: no run to plot")
    for r in items:
        if not isinstance(r, Run):
            raise TypeError(f"amfc.plot: expected amfc.Run objects (got {type(r).__name__})")
    Figure = _figure_class()
    fig = Figure(figsize=(10, 8), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[11, 9])
    others = iter(_OTHER_COLOURS * (1 + len(items) // len(_OTHER_COLOURS)))
    colours: Dict[str, Any] = {}
    for r in items:
        if r.controller not in colours:
            c = _CONTROLLER_COLOURS.get(r.controller)
            colours[r.controller] = _rgb(c if c is not None else next(others))
    first = items[0]
    top.plot(first.t_s * 1e3, first.r_m_per_s, color=_COMMAND, linestyle="--", linewidth=1, label="command r")
    if not any(r.controller == "model" for r in items):
        top.plot(first.t_s * 1e3, first.v_model_m_per_s, color=_rgb((0, 0, 0)), linewidth=1, label="model")
    for r in items:
        top.plot(r.t_s * 1e3, r.v_m_per_s, color=colours[r.controller], linewidth=2, label=r.controller)
    top.set_title(f"{first.scenario}: piston velocity")
    top.set_ylabel("v (m/s)")
    top.legend(loc="lower right")
    limit = first.current_limit_ma
    t_end = float(max(r.t_s[-1] for r in items if len(r))) * 1e3 if any(len(r) for r in items) else 1.0
    for n, sign in enumerate((1.0, -1.0)):
        bottom.plot(
            [0.0, t_end],
            [sign * limit, sign * limit],
            color=_LIMIT,
            linestyle=(0, (8, 6)),
            linewidth=1,
            label=f"+-{limit:g} mA limit" if n == 0 else "_nolegend_",
        )
    for r in items:
        if r.controller != "model":
            bottom.plot(r.t_s * 1e3, r.i_ma, color=colours[r.controller], linewidth=1, label=r.controller)
    bottom.set_title("valve current and its limits")
    bottom.set_xlabel("t (ms)")
    bottom.set_ylabel("i (mA)")
    bottom.legend(loc="upper right")
    for ax in (top, bottom):
        ax.grid(True, color=_GRID)
        ax.set_xlim(0.0, t_end)
    return fig


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if hasattr(value, "tolist") and hasattr(value, "shape"):
        return html.escape(str(value.tolist()))
    return html.escape(str(value))


class DesignReport(Dict[str, Any]):
    """The design report of :func:`amfc.design`: a dict (its keys and values are those of
    ``amfc design --json``) that a notebook shows as HTML tables (the AMFC's, its warnings
    listed below, then the observer section's, ``observer``).

    Examples
    --------
    >>> import amfc
    >>> d = amfc.design(amfc.Scenario.paper("fig4a"))
    >>> isinstance(d, dict), round(d["w_p_rad_per_s"], 2)
    (True, 182.11)
    >>> d._repr_html_().startswith("<table><caption>AMFC design</caption>")
    True
    """

    def _repr_html_(self) -> str:
        rows = []
        for key, value in self.items():
            if key in ("qtilde", "ultimate_bound", "warnings", "observer"):
                continue
            rows.append(f"<tr><td>{html.escape(key)}</td><td>{_cell(value)}</td></tr>")
        for q in self.get("qtilde", []):
            pd = "positive definite" if q.get("positive_definite") else "not positive definite"
            rows.append(
                f"<tr><td>Qtilde at Z2 = {_cell(q.get('z2'))}</td><td>eigenvalues "
                f"{_cell(q.get('eigenvalues'))}: {pd}</td></tr>"
            )
        bound = self.get("ultimate_bound", {})
        if bound:
            shown = ", ".join(f"{html.escape(k)} = {_cell(v)}" for k, v in bound.items())
            rows.append(f"<tr><td>ultimate_bound</td><td>{shown}</td></tr>")
        warnings = "".join(
            f"<li>{html.escape(w['message'])} ({html.escape(w['id'])})</li>" for w in self.get("warnings", [])
        )
        text = (
            "<table><caption>AMFC design</caption><thead><tr><th>key</th><th>value</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>"
        )
        if warnings:
            text += f"<p>warnings:</p><ul>{warnings}</ul>"
        observer = self.get("observer")
        if observer:
            orows = []
            for key, value in observer.items():
                if key == "warnings":
                    continue
                items = value.items() if key == "window" else [(key, value)]
                for k, v in items:
                    orows.append(f"<tr><td>{html.escape(k)}</td><td>{_cell(v)}</td></tr>")
            text += (
                "<table><caption>Observer design</caption><thead><tr><th>key</th><th>value</th>"
                f"</tr></thead><tbody>{''.join(orows)}</tbody></table>"
            )
            owarnings = "".join(f"<li>{html.escape(w)}</li>" for w in observer.get("warnings", []))
            if owarnings:
                text += f"<p>observer warnings:</p><ul>{owarnings}</ul>"
        return text
