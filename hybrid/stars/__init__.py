"""Stars: profiles (polytrope, MESA, StarSmasher/TWIN table), particle placement by stretch
mapping, and relaxation with a cache of relaxed stars."""
