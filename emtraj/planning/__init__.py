"""Planning: the strategies that turn a task into an audited plan.

The planner façade and its NLP cache (:mod:`.planner`), the adaptive B-spline strategy
(:mod:`.adaptive`), the constant-limit baseline (:mod:`.baseline`), the paper's study
(:mod:`.paper`), the plan itself (:mod:`.solution`) and its optimality gap (:mod:`.gap`).
"""
