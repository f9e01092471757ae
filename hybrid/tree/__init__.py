"""The k-d tree and the neighbour search on it: shared infrastructure of the SPH passes
(hybrid.sph) and the self-gravity (hybrid.gravity), which both import it from here and not
from each other.

``kdtree``: the tree (median splits along the longest extent, leaves of <= LEAF particles,
walk groups of <= GROUP), its refit to moved particles and per-node maxima. ``neighbours``:
candidate leaves of a box or a leaf (one walk per leaf of particles), minimum-image
distances, compressed neighbour lists.
"""
from hybrid.tree.kdtree import GROUP, LEAF, Tree, build_tree, node_hmax, refit_tree
from hybrid.tree.neighbours import (CHUNK_LEAVES, box_candidates, gather, gather_box,
                                    leaf_candidates, leaf_nodes, neighbour_lists,
                                    periodic_delta, point_node_dist2)

__all__ = ["GROUP", "LEAF", "Tree", "build_tree", "node_hmax", "refit_tree", "CHUNK_LEAVES",
           "box_candidates", "gather", "gather_box", "leaf_candidates", "leaf_nodes",
           "neighbour_lists", "periodic_delta", "point_node_dist2"]
