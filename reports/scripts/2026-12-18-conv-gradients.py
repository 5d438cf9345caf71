"""Issue 20 point 5, session 23: forward, data gradient and weight gradient of the UNet's
3 x 3 convolutions on the CPU, NCHW against channels_last (batch 8, 2 threads, fp32; the
best of 3 after a warm-up, ms).

    python reports/scripts/2026-12-18-conv-backward.py
"""

from __future__ import annotations

import time

import torch


def best_ms(f, n: int = 3) -> float:
    f()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return 1000.0 * min(times)


def main() -> None:
    torch.set_num_threads(2)
    g = torch.Generator().manual_seed(0)
    print("| conv (in -> out, side) | layout | forward | data gradient | weight gradient |")
    print("|---|---|---|---|---|")
    for cin, cout, side in ((48, 16, 240), (96, 32, 120), (16, 16, 240), (16, 48, 240)):
        for channels_last in (False, True):
            x = torch.randn(8, cin, side, side, generator=g)
            w = torch.randn(cout, cin, 3, 3, generator=g)
            go = torch.randn(8, cout, side, side, generator=g)
            if channels_last:
                x, w, go = (t.contiguous(memory_format=torch.channels_last) for t in (x, w, go))
            args = (go, x, w, None, [1, 1], [1, 1], [1, 1], False, [0, 0], 1)
            fwd = best_ms(lambda x=x, w=w: torch.nn.functional.conv2d(x, w, padding=1))
            bd = best_ms(lambda args=args: torch.ops.aten.convolution_backward(*args, [True, False, False]))
            bw = best_ms(lambda args=args: torch.ops.aten.convolution_backward(*args, [False, True, False]))
            layout = "channels_last" if channels_last else "NCHW"
            print(f"| {cin} -> {cout}, {side} | {layout} | {fwd:.0f} | {bd:.0f} | {bw:.0f} |")


if __name__ == "__main__":
    main()
