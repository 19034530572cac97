"""The robot model: a URDF and its motor table, and the electro-mechanical model of eqs. (2)–(11).

Where a robot's files are (:mod:`.sources`), reading and checking its URDF (:mod:`.urdf`,
:mod:`.urdf_checks`), locked and mimic joints (:mod:`.locking`), the robot ready for planning
(:mod:`.robot`), inverse dynamics as a CasADi expression (:mod:`.dynamics`), motors and
amplifiers (:mod:`.motors`), Coulomb friction (:mod:`.friction`) and the signals a trajectory
makes the motors see (:mod:`.signals`).
"""
