"""Planning: the strategies that turn a task into an audited plan.

The planner façade and its NLP cache (:mod:`.planner`); one family's solve, audit and repair
loop (:mod:`.family`, its repairs in :mod:`.repairs`, its starting guesses in :mod:`.starts`);
the strategies over it: the paper's search over segment counts (:mod:`.search`), the adaptive
B-spline (:mod:`.adaptive`) with its minimum-time second stage (:mod:`.second_stage`) and the
constant-limit baseline (:mod:`.baseline`); the paper's study (:mod:`.paper`), the plan itself
(:mod:`.solution`) and its optimality gap (:mod:`.gap`).
"""
