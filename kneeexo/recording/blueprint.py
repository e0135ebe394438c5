"""The default layouts saved in each recording (``rerun FILE.rrd`` opens them) and sent with
the live view of a search."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

__all__ = ["comparison_blueprint", "exo_blueprint", "live_blueprint", "scenario_blueprint",
           "walker_view"]


def walker_view(origin: str, name: str, x_mid: float, track: str | None) -> rrb.Spatial3DView:
    """A side view (from the walker's right) of the entities under ``origin``."""
    eye = rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[x_mid, 1.0, 4.5],
                            look_target=[x_mid, 0.8, 0.0], eye_up=[0.0, 1.0, 0.0],
                            tracking_entity=track)
    return rrb.Spatial3DView(origin=origin, name=name, eye_controls=eye,
                             line_grid=rrb.LineGrid3D(visible=True, spacing=0.5),
                             background=[24, 24, 28])


def _series(origin: str, name: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(origin=origin, name=name,
                              plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop))


def scenario_blueprint(curves: Sequence[tuple[str, str]],
                       activations: Sequence[tuple[str, str]]) -> rrb.Blueprint:
    """Walker (tracked) and status on the left; angle, moment, activation plots on the right.

    ``curves`` / ``activations``: (entity origin, panel title), angles first then moments.
    """
    half = len(curves) // 2
    plots = rrb.Vertical(
        rrb.Horizontal(*[_series(o, t) for o, t in curves[:half]], name="angles"),
        rrb.Horizontal(*[_series(o, t) for o, t in curves[half:]], name="moments"),
        rrb.Horizontal(*[_series(o, t) for o, t in activations], name="activations"),
        rrb.StateTimelineView(origin="/gait_state", name="controller state"),
        row_shares=[3, 3, 3, 1],
    )
    left = rrb.Vertical(
        walker_view("/walker", "walker", 0.5, "/walker/segments/torso"),
        rrb.TextDocumentView(origin="/status", name="status"),
        row_shares=[5, 1],
    )
    return rrb.Blueprint(rrb.Horizontal(left, plots, column_shares=[2, 3]),
                         rrb.TimePanel(timeline="time", expanded=True),
                         collapse_panels=True)


def comparison_blueprint(curves: Sequence[tuple[str, str]], n_walkers: int,
                         spacing_m: float) -> rrb.Blueprint:
    """The walkers side by side over the top, the overlaid gait-cycle curves below."""
    x_mid = 0.5 * spacing_m * (n_walkers - 1)
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(walker_view("/walkers", "walkers over one stride", x_mid, None),
                           rrb.TextDocumentView(origin="/status", name="scenarios"),
                           column_shares=[3, 1]),
            rrb.Horizontal(*[_series(o, t) for o, t in curves]),
            row_shares=[1, 1],
        ),
        rrb.TimePanel(timeline="gait_cycle_pct", expanded=True),
        collapse_panels=True,
    )


def exo_blueprint(rows: Sequence[tuple[str, str]], panels: Sequence[tuple[str, str]]
                  ) -> rrb.Blueprint:
    """One row per impedance set (``rows``: origin, title), one panel per signal in it
    (``panels``: sub-path, title), and the metrics table."""
    views = [rrb.Horizontal(*[_series(f"{origin}/{sub}", f"{title}: {ptitle}")
                              for sub, ptitle in panels], name=title)
             for origin, title in rows]
    return rrb.Blueprint(
        rrb.Vertical(*views, rrb.TextDocumentView(origin="/status", name="metrics")),
        rrb.TimePanel(timeline="time", expanded=True),
        collapse_panels=True,
    )


def live_blueprint(curves: Sequence[tuple[str, str]]) -> rrb.Blueprint:
    """The live view of a search (kneeexo.recording.live): the best walker so far and the
    status on the left, the optimizer's curves (``curves``: origin, title) in a grid on the
    right, the time panel following the newest generation."""
    left = rrb.Vertical(
        walker_view("/walker", "best walker so far", 0.5, "/walker/segments/torso"),
        rrb.TextDocumentView(origin="/status", name="search"),
        row_shares=[5, 1],
    )
    plots = rrb.Grid(*[_series(o, t) for o, t in curves], grid_columns=2)
    return rrb.Blueprint(rrb.Horizontal(left, plots, column_shares=[2, 3]),
                         rrb.TimePanel(timeline="generation", expanded=True,
                                       play_state="following"),
                         collapse_panels=True)
