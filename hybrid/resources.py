"""What a run will need of the machine, checked before anything is allocated.

A scene asking for more particles than the memory can hold should be told so at once, with
the key to change, rather than fail with numpy's MemoryError deep in the set-up (or push the
machine into swap). The figure per particle is measured (peak resident memory of a coupled
thesis-scene step against N, benchmarks/memory_per_particle.py; docs/performance.md).
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["bytes_per_particle", "available_memory", "check_memory"]


def bytes_per_particle(n_neighbours: int) -> float:
    """Peak resident bytes per SPH particle of a coupled run (gas arrays, the pair lists
    of ~1.5 n_neighbours + 16 int32 per particle, the force pass's per-work-item sums, the
    tree and the star's set-up), measured; see the module docstring."""
    return BASE_BYTES + LIST_BYTES * (1.5 * n_neighbours + 16)


# measured 2026-12-17 (benchmarks/memory_per_particle.py, thesis scene, C4 with 128
# neighbours, 3 steps): 3.2-4.5 kB per particle at N = 8e4-1.6e5, 3.7-9.3 kB at
# N = 5e3-4e4 where the peak is noisy; with these, 5.8 kB at 128 neighbours. The check
# refuses what cannot fit, not what nearly does.
BASE_BYTES = 5000.0
LIST_BYTES = 4.0


def available_memory() -> int | None:
    """Physical memory of this machine, or the cgroup's limit when lower [bytes]; None when
    neither can be read."""
    limits = []
    try:
        limits.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        pass
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            limits.append(int(text))
    return min(limits) if limits else None


def check_memory(scene) -> None:
    """SceneError naming the particle-number key when the run would need more memory than
    the machine has."""
    from hybrid.scene import SceneError

    if not scene.has_gas or scene.sph is None:
        return
    if scene.initial.kind == "evrard":
        key, n = "initial.n_particles", scene.initial.n_particles
    elif scene.initial_kind.box:
        return   # the test boxes: initial.resolution, small by design
    else:
        key, n = "star.n_particles", scene.star.n_particles
    need = n * bytes_per_particle(scene.sph.n_neighbours)
    have = available_memory()
    if have is not None and need > have:
        raise SceneError(key, f"got {n}: a run of {n:.3g} particles needs about "
                         f"{need / 2**30:.3g} GiB, and this machine has {have / 2**30:.3g} "
                         "GiB")
