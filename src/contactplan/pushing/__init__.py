"""Planar pushing as a shortest path in a graph of convex sets.

A disk pusher moves a polygonal slider on a table. Each contact mode (pusher sticking
on face i, or pusher moving freely in a collision-free region around the slider) is a
vertex of a graph; its quasi-static dynamics are a QCQP relaxed to a spectrahedron.
:class:`~contactplan.pushing.planner.PushingPlanner` runs the stages build → relax →
round → refine → certify (:mod:`contactplan.pushing.planner`) and returns a
:class:`~contactplan.pushing.result.PlanResult`.
"""
