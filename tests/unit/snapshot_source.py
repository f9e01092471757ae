"""Source arrays for the snapshot tests: every field random and distinct from every other, so
that a writer swapping two fields (or writing one twice) cannot pass."""
import numpy as np

from hybrid.state import GasState

# snapshot dataset -> GasState attribute
GAS_FIELDS = {"Coordinates": "pos", "Velocities": "vel", "Masses": "mass",
              "ParticleIDs": "ids", "InternalEnergy": "u", "Density": "rho",
              "SmoothingLength": "h", "MeanMolecularWeight": "mu",
              "FeedbackHeating": "du_fb"}
# snapshot dataset -> point-mass dict key
POINT_FIELDS = {"Coordinates": "positions", "Velocities": "velocities", "Masses": "masses",
                "Softening": "softenings"}


def snapshot_source(n: int = 57, seed: int = 11):
    """(gas, point_masses): n gas particles and three point masses (bh, core, companion)
    with values in disjoint ranges per field (no two fields can be mistaken for each
    other, even after a unit conversion by a constant factor) and IDs out of order."""
    rng = np.random.default_rng(seed)
    gas = GasState(pos=rng.normal(0.0, 2.0, (n, 3)), vel=rng.normal(0.0, 0.5, (n, 3)),
                   mass=rng.uniform(1e-4, 2e-4, n), u=rng.uniform(10.0, 20.0, n),
                   h=rng.uniform(0.05, 0.3, n), rho=rng.uniform(3.0, 7.0, n),
                   mu=rng.uniform(0.6, 1.2, n), ids=rng.permutation(n) + 1)
    gas.du_fb[:] = rng.uniform(1e-3, 2e-3, n)
    pts = {"masses": np.array([15.0, 1.3, 0.7]), "positions": rng.normal(0.0, 3.0, (3, 3)),
           "velocities": rng.normal(0.0, 1.0, (3, 3)), "kinds": ["bh", "core", "companion"],
           "softenings": np.array([0.1, 0.45, 0.25])}
    return gas, pts
