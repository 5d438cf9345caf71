"""Whether bf16 pays on this CPU: the one rule that training (`distnav train`) and the
navigator's network (navigator/agent/distance.py) use to choose their precision.

    from model.precision import cpu_bf16_is_native, resolve_cpu_bf16
    cpu_bf16_is_native()            # True where oneDNN computes bf16 in hardware
    resolve_cpu_bf16("auto")        # -> that; "on" -> True, "off" -> False

bf16 autocast is only fast where oneDNN has bf16 kernels: x86 CPUs with AVX-512 (core, VL,
BW, DQ; AVX512_BF16 and AMX do it in hardware) and ARM CPUs with the BF16 extension. On an
AVX2-only CPU (many laptops, AMD EPYC before Zen 4) oneDNN falls back to reference code:
measured on a 2-core AMD EPYC (AVX2) with torch 2.13, width 16, batch 8, a training step
ran at 0.55 samples/s in bf16 against 4.7 in fp32 (8.5x slower) and the context UNet's
inference took 810 against 93 ms (reports/2026-12-18-cpu-precision.md). There bf16 must be
off. The test is oneDNN's own (`torch.ops.mkldnn._is_mkldnn_bf16_supported`), with the
CPU's bf16 and AMX flags (torch.cpu) where that private op is missing.
"""

from __future__ import annotations

from functools import cache

import torch

__all__ = ["CPU_BF16_SETTINGS", "cpu_bf16_is_native", "resolve_cpu_bf16"]

CPU_BF16_SETTINGS = ("auto", "on", "off")


@cache
def cpu_bf16_is_native() -> bool:
    """True where bf16 convolutions run on oneDNN's bf16 kernels on this CPU."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        cpu = torch.cpu
        return any(getattr(cpu, name, lambda: False)() for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported"))


def resolve_cpu_bf16(setting: str) -> bool:
    """"auto": bf16 where this CPU computes it natively (cpu_bf16_is_native); "on": bf16;
    "off": fp32."""
    if setting not in CPU_BF16_SETTINGS:
        raise ValueError(f"--cpu_bf16 must be one of {CPU_BF16_SETTINGS}, got {setting!r}")
    return cpu_bf16_is_native() if setting == "auto" else setting == "on"
