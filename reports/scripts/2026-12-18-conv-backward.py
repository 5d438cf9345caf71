"""One convolution's forward and backward ms (batch 8, 2 threads), channels_last and NCHW, with and
without the input's gradient, then without oneDNN (reports/2026-12-18-cpu-precision.md section 3)."""

import time

import torch

torch.set_num_threads(2)


def timed(cin: int, cout: int, hw: int, channels_last: bool = True, input_grad: bool = True, reps: int = 3) -> tuple[float, float]:
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    conv = torch.nn.Conv2d(cin, cout, 3, 1, 1, bias=False).to(memory_format=fmt)
    x = torch.randn(8, cin, hw, hw).contiguous(memory_format=fmt).requires_grad_(input_grad)
    g = torch.randn(8, cout, hw, hw).contiguous(memory_format=fmt)
    conv(x).backward(g)
    t0 = time.perf_counter()
    for _ in range(reps):
        conv(x)
    fwd = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        conv(x).backward(g)
    bwd = (time.perf_counter() - t0) / reps - fwd
    return round(1000 * fwd, 1), round(1000 * bwd, 1)


SHAPES = ((48, 16, 240), (16, 16, 240), (96, 32, 120), (32, 32, 120), (32, 16, 240), (64, 16, 240))
for cin, cout, hw in SHAPES:
    print(cin, cout, hw, "CL", timed(cin, cout, hw), "NCHW", timed(cin, cout, hw, False), "CL no input grad",
          timed(cin, cout, hw, input_grad=False), flush=True)
print("without oneDNN")
with torch.backends.mkldnn.flags(enabled=False):
    for cin, cout, hw in SHAPES[:3]:
        print(cin, cout, hw, "CL", timed(cin, cout, hw), "NCHW", timed(cin, cout, hw, False), flush=True)
