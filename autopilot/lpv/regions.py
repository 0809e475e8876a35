"""LMI pole regions (Chilali & Gahinet 1996; thesis 2.3.1, docs/lpv_design.md §3)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np



class RegionExcludesPole(ValueError):
    """The region does not contain the prefilter pole (refused before any solve)."""


@dataclass(frozen=True)
class Region:
    """Intersection of up to three LMI regions in the complex plane.

    alpha : half-plane Re z < -alpha (decay rate) [1/s]; None to omit
    disk_r, disk_q : disk |z + q| < r [1/s]; disk_r None to omit
    cone_deg : cone |Im z| < -Re z tan(t), t = half-angle from the negative real axis [deg]; None to omit

    Only the half-plane holds under time-varying rho (quadratic stability with a common X); the
    disk and cone hold for frozen rho (Chilali, Gahinet & Apkarian 1999). A region to design for
    must also contain the prefilter pole (`require_pole`).
    """

    alpha: float | None = 1.0
    disk_r: float | None = 300.0
    disk_q: float = 0.0
    cone_deg: float | None = 45.0

    def __post_init__(self) -> None:
        for name in ("alpha", "disk_r", "disk_q", "cone_deg"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"region {name} must be finite, got {v}")
        if self.alpha is None and self.disk_r is None and self.cone_deg is None:
            raise ValueError("a region needs at least one of alpha, disk, cone")
        if self.disk_r is not None and self.disk_r <= 0.0:
            raise ValueError(f"disk radius must be > 0, got {self.disk_r}")
        if self.cone_deg is not None and not (0.0 < self.cone_deg < 90.0):
            raise ValueError(f"cone half-angle must be in (0, 90) deg, got {self.cone_deg}")

    def contains(self, z: complex, tol: float = 0.0) -> bool:
        """Whether z lies in the region, with `tol` of slack inward (tol > 0 is stricter)."""
        z = complex(z)
        if self.alpha is not None and not (z.real < -self.alpha - tol):
            return False
        if self.disk_r is not None and not (abs(z + self.disk_q) < self.disk_r - tol):
            return False
        if self.cone_deg is not None:
            t = math.radians(self.cone_deg)
            # signed distance to the cone's boundary lines
            if not (abs(z.imag) * math.cos(t) + z.real * math.sin(t) < -tol):
                return False
        return True

    def distance_inside(self, eigs: np.ndarray) -> float:
        """Smallest distance of any eigenvalue to the region's boundary (negative if outside)."""
        eigs = np.asarray(eigs, dtype=complex)
        d = np.full(eigs.shape, np.inf)
        if self.alpha is not None:
            d = np.minimum(d, -self.alpha - eigs.real)
        if self.disk_r is not None:
            d = np.minimum(d, self.disk_r - np.abs(eigs + self.disk_q))
        if self.cone_deg is not None:
            t = math.radians(self.cone_deg)
            d = np.minimum(d, -(np.abs(eigs.imag) * math.cos(t) + eigs.real * math.sin(t)))
        return float(np.min(d))

    def as_dict(self) -> dict:
        return {"alpha": self.alpha, "disk_r": self.disk_r, "disk_q": self.disk_q, "cone_deg": self.cone_deg}

    def describe(self) -> str:
        parts = []
        if self.alpha is not None:
            parts.append(f"Re z < -{self.alpha:g}")
        if self.disk_r is not None:
            parts.append(f"|z + {self.disk_q:g}| < {self.disk_r:g}")
        if self.cone_deg is not None:
            parts.append(f"cone {self.cone_deg:g} deg")
        return "region {" + ", ".join(parts) + "}"


def require_pole(region: Region, pole_rad_s: float) -> None:
    """Raise `RegionExcludesPole` unless -pole lies in the region. The product designs only for
    regions that contain the open-loop pole of the prefilter rows (100 rad/s, or 1/motor_tau_s with
    the motor as prefilter; docs/lpv_design.md §3)."""
    if not region.contains(-pole_rad_s):
        raise RegionExcludesPole(f"{region.describe()} does not contain the prefilter pole -{pole_rad_s:g} "
                                 "(docs/lpv_design.md §3)")
