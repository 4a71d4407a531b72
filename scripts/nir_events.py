#!/usr/bin/python3
"""Writes the event streams docs/NIR.md runs the NIR paper's graphs on.

  lif      the LIF task's input (paper/01_lif): 100 values, each followed by
           nine zeros, one sample of 1000 steps, one input.
  random   independent spikes with probability --rate per input and step
           (the Braille graphs: 12 inputs, 256 steps).
  saccade  2 x 34 x 34 ON/OFF events of a random image of four strokes moved
           along three saccades (right-down, left-down, up; 2 to 4 pixels),
           as N-MNIST's camera records a digit, plus 0.2 % noise events on
           the ON channel (the CNN; the N-MNIST set itself is not shipped).

Output: EVENTS.npy of shape (samples, T, inputs), uint8 0/1, which
`loihi-emu run --events`, `loihi-emu reference --events` and
`sddpgc verify --events` read. Needs numpy (Debian python3-numpy).
"""
import argparse

import numpy as np

LIF_SEQUENCE = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0, 1, 0, 1, 0, 0,
                1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0,
                0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0,
                0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]


def lif():
    x = np.zeros((1, 1000, 1), np.uint8)
    x[0, ::10, 0] = LIF_SEQUENCE
    return x


def strokes(rng, side=34, count=4, length=12):
    img = np.zeros((side, side), bool)
    for _ in range(count):
        x, y = 3 + rng.random() * 28, 3 + rng.random() * 28
        a = rng.random() * 2 * np.pi
        for _ in range(length):
            if 0 <= int(x) < side and 0 <= int(y) < side:
                img[int(y), int(x)] = True
            x += np.cos(a)
            y += np.sin(a)
    return img


def saccade(samples, steps, rng):
    out = np.zeros((samples, steps, 2, 34, 34), np.uint8)
    third = steps // 3
    for s in range(samples):
        img = strokes(rng)

        def frame(t):
            f = (t % third) / third
            if t < third:
                dx, dy = 2 * f, 2 * f
            elif t < 2 * third:
                dx, dy = 2 - 2 * f, 2 + 2 * f
            else:
                dx, dy = 0, 4 - 4 * f
            shifted = np.zeros_like(img)
            ix, iy = int(dx), int(dy)
            shifted[iy:, ix:] = img[:34 - iy, :34 - ix]
            return shifted

        previous = frame(0)
        for t in range(1, steps):
            now = frame(t)
            out[s, t, 0] = now & ~previous
            out[s, t, 1] = ~now & previous
            out[s, t, 0] |= rng.random((34, 34)) < 0.002
            previous = now
    return out.reshape(samples, steps, 2 * 34 * 34)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("kind", choices=["lif", "random", "saccade"])
    p.add_argument("-o", "--output", required=True, help="EVENTS.npy to write")
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--steps", type=int, default=256, help="T per sample")
    p.add_argument("--inputs", type=int, default=12, help="inputs (random)")
    p.add_argument("--rate", type=float, default=0.2, help="spike probability per step (random)")
    p.add_argument("--seed", type=int, default=7)
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    if a.kind == "lif":
        x = lif()
    elif a.kind == "random":
        x = (rng.random((a.samples, a.steps, a.inputs)) < a.rate).astype(np.uint8)
    else:
        x = saccade(a.samples, a.steps, rng)
    np.save(a.output, x)


if __name__ == "__main__":
    main()
