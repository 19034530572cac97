"""Drives: which motors exist and whether a motor table fits its robot.

Datasheet catalogues of motors, gearheads and amplifiers (:mod:`.catalog`, data in
``catalogs/``), the sizing report of a motor table (:mod:`.sizing`) and a drafted motor table for
a URDF that has none (:mod:`.drafting`).
"""
