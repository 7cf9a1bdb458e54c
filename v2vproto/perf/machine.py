"""What a benchmark ran on, recorded beside its ratios (#17 item 3).

The pipeline's own Python work moves from one CPU to another while the
ECDSA verify moves less, so a ratio to the verify limit means little
without the machine: :func:`machine_info` gives the CPU model, the core
counts, the Python, ``cryptography`` and OpenSSL versions and the load
average; :func:`verify_rate` measures the bare OpenSSL P-256 verify rate
(the limit every ratio is taken against) in a short loop.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path
from typing import Any

__all__ = ["cpu_model", "load_average", "machine_info", "verify_rate"]


def cpu_model() -> str:
    """The CPU's model name (``lscpu``'s "Model name"), or what the platform says."""
    try:
        for line in Path("/proc/cpuinfo").read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Model name", "Processor", "cpu model") and value.strip():
                return value.strip()
    except OSError:
        pass
    if platform.system() == "Darwin":
        import subprocess

        try:
            got = subprocess.run(["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True, text=True, timeout=5)
            if got.returncode == 0 and got.stdout.strip():
                return got.stdout.strip()
        except (OSError, subprocess.SubprocessError):
            pass
    return platform.processor() or platform.machine() or "unknown"


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    if not hasattr(os, "getloadavg"):
        return None
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _openssl_version() -> str | None:
    try:
        from cryptography.hazmat.backends.openssl.backend import backend

        return str(backend.openssl_version_text())
    except Exception:  # noqa: BLE001 - a backend without the call: unknown
        return None


def machine_info() -> dict[str, Any]:
    """CPU model, cores, Python, cryptography and OpenSSL versions, load average."""
    from cryptography import __version__ as crypto_version

    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "cpuModel": cpu_model(),
        "cpuCount": os.cpu_count(),
        "usableCores": usable,
        "machine": platform.machine(),
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "cryptography": crypto_version,
        "openssl": _openssl_version(),
        "loadAverage": load_average(),
    }


def verify_rate(seconds: float = 1.0) -> float:
    """Bare ECDSA P-256 / SHA-256 verifies per second of process CPU time on
    this core (the limit of v2v bench), over at least ``seconds``."""
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec

    key = ec.derive_private_key(0x5EED, ec.SECP256R1())
    pub = key.public_key()
    alg = ec.ECDSA(hashes.SHA256())
    message = bytes(64)
    signature = key.sign(message, alg)
    done, t0 = 0, time.process_time()
    while True:
        for _ in range(200):
            pub.verify(signature, message, alg)
        done += 200
        spent = time.process_time() - t0
        if spent >= seconds:
            return done / spent
