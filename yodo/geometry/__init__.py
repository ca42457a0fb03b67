"""Pure geometry: planar polygons, extruded solids, symmetry groups, rigid transforms."""
