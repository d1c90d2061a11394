"""Where and at what precision the encoder runs: device, autocast dtype, CPU bf16 support."""

from __future__ import annotations

import contextlib
from pathlib import Path

import torch


def cpu_supports_bf16() -> bool:
    """True on CPUs with native bf16 matrix units (AMX-BF16 or AVX512-BF16)."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:  # not Linux: fall back to what torch's dispatcher reports
        return torch.backends.cpu.get_cpu_capability().startswith("AVX512")
    return "amx_bf16" in flags or "avx512_bf16" in flags


def resolve_precision(name: str, device: torch.device) -> str:
    """'auto' -> bf16 (or fp16 on GPUs without bf16) on CUDA, bf16 on bf16-capable CPUs, else fp32."""
    if name != "auto":
        return name
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
    return "bf16" if cpu_supports_bf16() else "fp32"


_DTYPES = {"bf16": torch.bfloat16, "fp16": torch.float16}


def autocast(device: torch.device, precision: str) -> contextlib.AbstractContextManager:
    """The autocast context for one batch (a no-op for fp32)."""
    if precision == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=_DTYPES[precision])
