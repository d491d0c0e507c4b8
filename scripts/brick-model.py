#!/usr/bin/env python3
"""Writes an LDraw model of mixed bricks for the design view's benchmark: a wall in a
running bond between two round towers, and a dome behind it, all of library bricks
(3001 2x4, 3010 1x4, 3004 1x2, 3003 2x2, 3005 1x1) in a few colours.

    python3 scripts/brick-model.py OUT.ldr [--size 1.0]

--size scales every dimension (the wall's length and height, the towers' and the
dome's radius); at 1.0 the model has some 2,900 bricks, about 1.2 million triangles
with the full LDraw library (`konstrukt inspect OUT.ldr` counts them). The output is
the same bytes for the same arguments. LDraw's -Y is up; a brick is 24 LDU high and
a stud 20 LDU across.
"""

import argparse
import math

COLORS = [4, 14, 1, 15, 2, 71, 72, 0]


def line(color: int, pos, rows, part: str) -> str:
    """One type-1 line; `rows` is the 3x3 matrix by rows."""
    nums = [*pos, *rows[0], *rows[1], *rows[2]]
    text = " ".join(f"{v:.4f}".rstrip("0").rstrip(".") if v != 0 else "0" for v in nums)
    return f"1 {color} {text} {part}"


def turn(theta: float):
    """Rows of the rotation about Y that takes the brick's X axis to the tangent of a
    circle at angle `theta` (its Z axis points to the centre)."""
    s, c = math.sin(theta), math.cos(theta)
    return [[-s, 0, -c], [0, 1, 0], [c, 0, -s]]


IDENT = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]


def wall(out, length_studs: int, rows: int, z: float, x0: float):
    """A running bond of 2x4 bricks, ends filled with 2x2 bricks on odd rows."""
    for row in range(rows):
        y = -24 * row
        color = COLORS[row % 4]
        x = x0
        end = x0 + length_studs * 20
        if row % 2:
            out.append(line(color, (x + 20, y, z), IDENT, "3003.dat"))
            x += 40
        while x + 80 <= end:
            out.append(line(color, (x + 40, y, z), IDENT, "3001.dat"))
            x += 80
        if x + 40 <= end:
            out.append(line(color, (x + 20, y, z), IDENT, "3003.dat"))


def ring(out, cx: float, cz: float, radius: float, y: float, color: int, offset: float):
    """A ring of 1x4 bricks (1x2 where the circle is small) tangent to a circle."""
    part, width = ("3010.dat", 80) if radius > 200 else ("3004.dat", 40)
    if radius < 30:
        out.append(line(color, (cx, y, cz), IDENT, "3005.dat"))
        return
    n = max(3, int(2 * math.pi * radius / width))
    for k in range(n):
        theta = 2 * math.pi * (k + offset) / n
        pos = (cx + radius * math.cos(theta), y, cz + radius * math.sin(theta))
        out.append(line(color, pos, turn(theta), part))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the .ldr file to write")
    ap.add_argument("--size", type=float, default=1.0, help="scale of the model")
    args = ap.parse_args()
    if not (0.05 <= args.size <= 20):
        ap.error("--size must be between 0.05 and 20")
    s = args.size
    out = [
        f"0 Wall, towers and dome of mixed bricks (size {s:g})",
        "0 Name: brick-model.ldr",
        "0 Author: scripts/brick-model.py",
        "0 BFC CERTIFY CCW",
    ]
    length = max(8, int(120 * s) // 4 * 4)  # studs
    rows = max(2, int(30 * s))
    half = length * 10
    wall(out, length, rows, 0.0, -half)
    # Two towers at the ends, a little taller than the wall.
    tower_r = max(40.0, 160.0 * s)
    for cx in (-half - tower_r, half + tower_r):
        for row in range(int(rows * 1.4)):
            ring(out, cx, 0.0, tower_r, -24 * row, COLORS[4 + row % 2], 0.5 * (row % 2))
    # A dome behind the wall: rings of a hemisphere, one brick high each.
    dome_r = max(60.0, 400.0 * s)
    cz = dome_r + 100
    layers = int(dome_r / 24)
    for k in range(layers):
        h = 24 * k
        r = math.sqrt(max(dome_r * dome_r - h * h, 0.0))
        ring(out, 0.0, cz, r, -h, COLORS[6 + k % 2], 0.5 * (k % 2))
    with open(args.out, "w", encoding="ascii", newline="\n") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
