"""The paper's three tasks as ManiSkill3 envs. Importing this package registers their ids."""

from yodo.sim.tasks import battery_assembly, battery_standing, gear_insertion  # noqa: F401

TASK_IDS = {
    "gear_insertion": "YODO-GearInsertion-v1",
    "battery_standing": "YODO-BatteryStanding-v1",
    "battery_assembly": "YODO-BatteryAssembly-v1",
}
