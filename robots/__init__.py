"""Robot folders shipped with emtraj (installed as the package ``emtraj.robots``).

Each folder holds a ``motors.toml`` and either a ``robot.urdf`` or a ``[robot] urdf = ...`` line
naming one; ``emtraj.load_robot("scara_irccyn")`` finds them by folder name.
"""
