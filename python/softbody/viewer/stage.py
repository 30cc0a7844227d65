"""What a frame shows, whatever it is drawn into (the window, or the offscreen canvas
of a recording): the camera and its framing rules, the strain scale, the readout,
which springs are drawn (torn ones are not), and the obstacles."""

from __future__ import annotations

import time

import numpy as np

from .. import Config, grid
from . import measures
from .camera import Bounds, Camera
from .colours import StrainScale, sample_strains
from .controller import FrameSource
from .geometry import FAMILIES, bounds, line_stride
from .overlay import TextPainter
from .readout import Readout, help_lines, live_readout, video_readout
from .renderer import ClothRenderer

READOUT_REFRESH_S = 0.1  # the live readout's numbers change 10 times a second
READOUT_GAP_PX = 8  # the readout box sits this far from the top-left corner
# Cells inside out after P->top or a release are the specification's model (structural
# springs only: nothing resists a cell folding over), not a bug: the readout says so.
BUCKLED_HINT = (
    "{n} cells turned inside out: the specification's cloth has structural springs only, "
    "which let a cell fold over; K adds shear springs, which hold cells square"
)
FALLEN_HINT = "the cloth is out of view: F follows it again, R resets it, P pins it again"
# Lines closer than this on screen blur into moiré (and cost the rasteriser as much as
# any): a denser cloth is drawn with every k-th row and column of springs.
MIN_LINE_GAP_PX = 3.0
# The view at rest takes in a floor only this close below the cloth and its circles
# (in cloth heights): a floor far below would shrink the cloth to a few pixels.
FLOOR_FRAMED_WITHIN = 1.0
# Which of the shear and bend springs (where they are on) are drawn; L steps through
# these. Bend springs at rest lie on the structural lines, under them: drawing them
# costs a third of the lines for the chords they show across folds, so by default only
# the shear springs are drawn (128x128 on llvmpipe: paint 13 ms shear, 19 ms both).
EXTRA_DRAWING = (frozenset({"shear"}), frozenset({"shear", "bend"}), frozenset())


class Stage:
    """Framing, colours and readout of one view of a FrameSource."""

    def __init__(
        self,
        source: FrameSource,
        *,
        video_fps: float | None = None,
        strain_scale: float | None = None,
    ) -> None:
        self.source = source
        self.video_fps = video_fps  # set: the readout is a video's
        self.camera = Camera()
        self.strain = StrainScale(strain_scale)
        self.text = TextPainter()
        self.renderer: ClothRenderer | None = None
        self.auto_fit = True
        self.all_springs = False  # True: every spring, however dense on screen
        self.extra_springs = EXTRA_DRAWING[0]  # which of shear and bend are drawn (L)
        self.strides = (1, 1)
        self.hold_view = False  # the user is dragging a point: the view must not slide
        self.hint = ""
        self.title = ""  # a first readout line (a comparison video's)
        self.readout_interval_s = 0.0 if video_fps else READOUT_REFRESH_S
        self.video_frames = 0  # frames of the video so far, this one included
        self._readout_at = -1e9
        self._readout: Readout | None = None
        self.positions = source.sim.positions
        self.pinned = source.sim.pinned
        self.broken: np.ndarray | None = None  # torn springs' bits, when tearing is on
        self.torn = 0  # how many springs have torn
        self.largest: float | None = None  # the largest strain, where springs can tear
        self._step_seen = 0  # the step count last synced (fewer now: the run restarted)
        self.inverted = 0  # cells inside out, where no shear springs are on

    def initialize_gl(self) -> None:
        cfg = self.source.sim.config
        self.renderer = ClothRenderer(cfg.rows, cfg.cols, cfg.rest_length)

    # --- framing -------------------------------------------------------------------
    def _readout_image(self, width: int, height: int, dpr: float, **readout_args):
        """The readout's image for this size; the camera keeps the cloth below it."""
        self.camera.resize(width, height)
        img = self.text.readout(self.readout(**readout_args), width, height, dpr)
        self.camera.inset_top_px = int(img.height() / dpr) + 2 * READOUT_GAP_PX
        return img

    def fit_to_rest(self, width: int | None = None, height: int | None = None) -> None:
        if width is not None:
            self._readout_image(width, height, 1.0)
        self.camera.fit(scene_bounds(self.source.sim.config))
        self.auto_fit = True

    def fit_to_cloth(self) -> None:
        """F: the cloth where it is now, its obstacles with it; the view then follows it
        again, falling or not."""
        self.camera.fit(with_obstacles(bounds(self.positions), self.source.sim.config))
        self.auto_fit = True

    def _follow(self, pinned_any: bool) -> Bounds:
        """Keep the cloth and its obstacles in view: zooming out for a hanging cloth,
        sliding with one that falls free. Once the user pans or zooms the view is theirs;
        a hint says how to find the cloth again."""
        cloth = bounds(self.positions)
        b = with_obstacles(cloth, self.source.sim.config)
        grab = self.source.grab
        if grab is not None:  # a scripted grab: keep its target in view too
            x, y = grab.target
            b = (min(b[0], x), max(b[1], x), min(b[2], y), max(b[3], y))
        if self.auto_fit and not self.hold_view:
            if pinned_any:
                self.camera.follow(b)
            else:
                self.camera.track(b)
        self.hint = "" if self.camera.overlaps(cloth) else FALLEN_HINT
        return cloth

    def spring_kinds(self) -> frozenset[str]:
        """The spring families drawn: structural always; shear and bend where they are
        on, chosen to be drawn (``extra_springs``, L), and every spring is drawn (no
        strides)."""
        cfg = self.source.sim.config
        kinds = {"structural"}
        if self.strides == (1, 1):
            on = {k for k, c in (("shear", cfg.shear_coeff), ("bend", cfg.bend_coeff)) if c}
            kinds |= on & self.extra_springs
        return frozenset(kinds)

    def cycle_extra_springs(self) -> frozenset[str]:
        """L: shear drawn -> shear and bend drawn -> neither -> shear."""
        i = EXTRA_DRAWING.index(self.extra_springs) if self.extra_springs in EXTRA_DRAWING else -1
        self.extra_springs = EXTRA_DRAWING[(i + 1) % len(EXTRA_DRAWING)]
        return self.extra_springs

    def _choose_strides(self, b: Bounds) -> None:
        rows, cols = self.source.sim.shape
        if self.all_springs:
            self.strides = (1, 1)
            return
        px = 1.0 / self.camera.world_per_pixel()
        row_px = (b[3] - b[2]) * px / max(rows - 1, 1)
        col_px = (b[1] - b[0]) * px / max(cols - 1, 1)
        self.strides = (
            line_stride(row_px, MIN_LINE_GAP_PX, self.strides[0]),
            line_stride(col_px, MIN_LINE_GAP_PX, self.strides[1]),
        )

    # --- per frame -----------------------------------------------------------------
    def sync(self, *, refresh: bool = False) -> None:
        """Read the simulation's state for the next paint: positions, pins, framing,
        colour scale (no GL: the upload happens in paint)."""
        src = self.source
        sim = src.sim
        self.positions = sim.positions
        self.pinned = sim.pinned
        self._read_broken(sim)
        b = self._follow(bool(self.pinned.any()))
        self._choose_strides(b)
        now = time.perf_counter()
        if refresh or now - self._readout_at >= self.readout_interval_s:
            if sim.step_count < self._step_seen:  # R: the scale follows the new run
                self.strain.restart()
            self._step_seen = sim.step_count
            if src.colour_by_strain and not src.diverged:  # a diverging frame sets nothing
                strains = sample_strains(self.positions, sim.config.rest_length, self.broken)
                self.strain.update(strains, settled=measures.settled(sim))
            cfg = sim.config
            self.inverted = 0 if cfg.shear_coeff else measures.inverted_cells(self.positions)
            self.largest = None
            if sim.config.tear_strain is not None:  # the threshold is read against it
                s = measures.strains(self.positions, sim.config, self.broken)
                self.largest = float(s.max()) if len(s) else 0.0
            self._readout = None  # rebuilt at the next paint
            self._readout_at = now

    def _read_broken(self, sim) -> None:
        """The torn springs, only where the config lets springs tear (a copy of one
        byte per point); counted again only when they changed."""
        if sim.config.tear_strain is None:
            self.broken, self.torn = None, 0
            return
        bits = sim.broken_springs
        if self.broken is None or not np.array_equal(bits, self.broken):
            self.torn = int(np.unpackbits(bits).sum())
        self.broken = bits

    def readout(self, fps: float = 0.0, sim_rate: float = 0.0, extra: str = "") -> Readout:
        if self._readout is None:
            src = self.source
            if self.video_fps:
                seconds = self.video_frames / self.video_fps
                self._readout = video_readout(
                    src, seconds, self.strain, torn=self.torn, largest=self.largest
                )
            else:
                self._readout = live_readout(
                    src,
                    fps,
                    sim_rate,
                    self.strain,
                    extra=extra,
                    torn=self.torn,
                    largest=self.largest,
                )
            if self.title:
                self._readout.lines.insert(0, self.title)
            if self.strides != (1, 1):
                kr, kc = self.strides
                cfg = src.sim.config
                hidden = " (no shear or bend springs)" if cfg.shear_coeff or cfg.bend_coeff else ""
                self._readout.lines.append(
                    f"springs of {_nth(kr)} row and {_nth(kc)} column drawn{hidden}"
                    + ("" if self.video_fps else " (A: all)")
                )
            if self.inverted and not self.video_fps:
                self._readout.lines.append(BUCKLED_HINT.format(n=f"{self.inverted:,}"))
            if self.hint:
                self._readout.lines.append(self.hint)
        return self._readout

    def grab_marker(self):
        """The grab to mark, or None: none once its point has torn out of the cloth (the
        mouse may keep it, but a marker on a lone point reads as holding the cloth)."""
        g = self.source.grab
        if g is None or self.broken is None:
            return g
        return None if torn_out(self.broken, g.row, g.col, self.source.sim.config) else g

    def overlays(self, width: int, height: int, dpr: float = 1.0, **readout_args) -> list:
        """The text boxes as (image, x, y), device pixels from the top-left: the readout,
        and the help centred below it (never over it, however small the window)."""
        img = self._readout_image(width, height, dpr, **readout_args)
        gap = int(READOUT_GAP_PX * dpr)
        overlays = [(img, gap, gap)]
        if self.source.show_help and not self.video_fps:
            help_img = self.text.help(help_lines(self.source), width, height, dpr)
            x = max(gap, (int(width * dpr) - help_img.width()) // 2)
            y = max(2 * gap + img.height(), (int(height * dpr) - help_img.height()) // 2)
            overlays.append((help_img, x, y))
        return overlays

    def paint(
        self, width: int, height: int, dpr: float = 1.0, origin=(0, 0), **readout_args
    ) -> None:
        """Draw the frame into the bound framebuffer: width x height logical pixels,
        the viewport's bottom-left corner at ``origin`` (device pixels)."""
        overlays = self.overlays(width, height, dpr, **readout_args)
        r = self.renderer
        cfg = self.source.sim.config
        r.set_springs(self.spring_kinds(), *self.strides, self.broken)
        r.set_obstacles(cfg.circles, cfg.floor)
        r.set_positions(self.positions)
        r.set_pins(self.pinned)
        g = self.grab_marker()
        r.set_grab(None if g is None else tuple(self.positions[g.row, g.col]), g and g.target)
        r.draw(
            self.camera.matrix(),
            (int(width * dpr), int(height * dpr)),
            strain_scale=self.strain.value,
            by_strain=self.source.colour_by_strain,
            overlays=overlays,
            dpr=dpr,
            origin=origin,
            view_rect=self.camera.world_rect(),
        )


def torn_out(broken: np.ndarray, row: int, col: int, cfg: Config) -> bool:
    """Whether every spring of point (row, col), its own and its neighbours' to it, has
    torn (Simulation.broken_springs' bits; the families that are on)."""
    rows, cols = broken.shape
    on = {"structural": True, "shear": cfg.shear_coeff > 0, "bend": cfg.bend_coeff > 0}
    for f in FAMILIES:
        if not on[f.kind]:
            continue
        for r, c, owner in ((row + f.dr, col + f.dc, (row, col)), (row - f.dr, col - f.dc, None)):
            if 0 <= r < rows and 0 <= c < cols:
                r0, c0 = owner or (r, c)
                if not broken[r0, c0] & f.bit:
                    return False
    return True


def scene_bounds(cfg: Config) -> Bounds:
    """What the view at rest frames: the cloth at rest and its obstacles."""
    return with_obstacles(bounds(grid.rest_positions(cfg)), cfg)


def with_obstacles(b: Bounds, cfg: Config) -> Bounds:
    """The rectangle grown to take in the circles whole and a floor that lies within
    FLOOR_FRAMED_WITHIN cloth heights below them."""
    xmin, xmax, ymin, ymax = b
    for x, y, r in cfg.circles:
        xmin, xmax = min(xmin, x - r), max(xmax, x + r)
        ymin, ymax = min(ymin, y - r), max(ymax, y + r)
    reach = FLOOR_FRAMED_WITHIN * max(ymax - ymin, cfg.spacing)
    if cfg.floor is not None and ymin - reach <= cfg.floor <= ymax:
        ymin = min(ymin, cfg.floor)
    return xmin, xmax, ymin, ymax


def _nth(k: int) -> str:
    return "every" if k == 1 else f"every {({2: '2nd', 3: '3rd'}).get(k, f'{k}th')}"
