"""Motion planning for the cell's arm: RRT* in joint space (OMPL) and time parameterisation.

Policy-side code: it sees the robot model and obstacles it is given, never ``yodo.sim``.
"""
