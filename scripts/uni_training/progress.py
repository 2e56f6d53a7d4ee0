"""A progress bar on stderr and the loss plot (Pillow only)."""

import math
import os
import sys
import time


class Progress:
    """`desc [#####.....] done/total unit rate ETA extra` on one stderr line (a tty), or a line every `every_s`
    seconds (a pipe or a file).  quiet: nothing."""

    def __init__(self, total, desc, unit="ex", quiet=False, every_s=None, stream=None):
        self.total = max(0, int(total))
        self.desc = desc
        self.unit = unit
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s if every_s is not None else (0.5 if self.tty else 15.0)
        self.done = 0
        self.t0 = time.monotonic()
        self.last = -1e9
        self.drawn = -1
        self.extra = ""

    def update(self, n=1, extra=None):
        self.done += n
        if extra is not None:
            self.extra = extra
        now = time.monotonic()
        if now - self.last >= self.every_s or self.done >= self.total:
            self.last = now
            self._draw(now)

    def _draw(self, now):
        if self.quiet:
            return
        self.drawn = self.done
        el = max(now - self.t0, 1e-9)
        rate = self.done / el
        frac = self.done / self.total if self.total else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        bar = "#" * int(20 * frac) + "." * (20 - int(20 * frac))
        line = (f"{self.desc} [{bar}] {self.done}/{self.total} {self.unit} {rate:.1f} {self.unit}/s "
                f"elapsed {_fmt(el)} ETA {_fmt(eta)} {self.extra}")
        if self.tty:
            self.stream.write("\r" + line[:200].ljust(100))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self):
        if not self.quiet:
            if self.drawn != self.done:
                self._draw(time.monotonic())
            if self.tty:
                self.stream.write("\n")
                self.stream.flush()
        return time.monotonic() - self.t0


def _fmt(s):
    if not math.isfinite(s):
        return "?"
    s = int(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]


def plot_losses(path, epochs, panels, title, log_y=True, width=900, panel_height=300):
    """Line plots over the epochs, one panel per (ylabel, [(label, [values])]) stacked vertically (PNG with
    Pillow); None / NaN are gaps."""
    from PIL import Image, ImageDraw, ImageFont
    height = 36 + panel_height * len(panels) + 30
    img = Image.new("RGB", (width, height), (255, 255, 255))
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default()
    d.text((70, 12), title, fill=(0, 0, 0), font=font)
    for k, (ylabel, series) in enumerate(panels):
        top = 36 + k * panel_height
        _panel(d, font, (70, top + 20, width - 230, panel_height - 50), list(epochs), series, ylabel, log_y,
               last=k == len(panels) - 1)
    _save(img, path)


def _panel(d, font, box, xs, series, ylabel, log_y, last):
    left, top, pw, ph = box
    d.rectangle([left, top, left + pw, top + ph], outline=(0, 0, 0))
    d.text((4, top - 16), ylabel + (" (log)" if log_y else ""), fill=(0, 0, 0), font=font)
    vals = [v for _, ys in series for v in ys if v is not None and math.isfinite(v) and (v > 0 or not log_y)]
    if not vals or not xs:
        d.text((left + 10, top + 10), "no data", fill=(0, 0, 0), font=font)
        return
    lo, hi = min(vals), max(vals)
    if log_y:
        lo, hi = math.log10(lo), math.log10(hi)
    if hi - lo < 1e-9:
        lo, hi = lo - 0.5, hi + 0.5
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    x0, x1 = min(xs), max(xs)
    if x1 == x0:
        x0, x1 = x0 - 0.5, x1 + 0.5

    def px(x):
        return left + (x - x0) / (x1 - x0) * pw

    def py(v):
        y = math.log10(v) if log_y else v
        return top + (hi - y) / (hi - lo) * ph

    for i in range(5):  # y grid
        y = lo + (hi - lo) * i / 4
        yy = top + (hi - y) / (hi - lo) * ph
        d.line([left, yy, left + pw, yy], fill=(225, 225, 225))
        d.text((4, yy - 6), f"{10 ** y:.3g}" if log_y else f"{y:.3g}", fill=(0, 0, 0), font=font)
    step = max(1, int(math.ceil(len(xs) / 10)))
    for x in xs[::step]:
        d.line([px(x), top + ph, px(x), top + ph + 4], fill=(0, 0, 0))
        d.text((px(x) - 4, top + ph + 8), str(x), fill=(0, 0, 0), font=font)
    if last:
        d.text((left + pw // 2 - 15, top + ph + 22), "epoch", fill=(0, 0, 0), font=font)
    for k, (label, ys) in enumerate(series):
        col = COLOURS[k % len(COLOURS)]
        pts = [(px(x), py(v)) for x, v in zip(xs, ys)
               if v is not None and math.isfinite(v) and (v > 0 or not log_y)]
        if len(pts) > 1:
            d.line(pts, fill=col, width=2)
        for p in pts:
            d.ellipse([p[0] - 3, p[1] - 3, p[0] + 3, p[1] + 3], fill=col)
        ly = top + 4 + 14 * k  # legend right of the panel
        d.line([left + pw + 10, ly + 6, left + pw + 30, ly + 6], fill=col, width=3)
        d.text((left + pw + 35, ly), label, fill=(0, 0, 0), font=font)


def _save(img, path):
    partial = path + ".partial"
    img.save(partial, format="PNG")
    os.replace(partial, path)
