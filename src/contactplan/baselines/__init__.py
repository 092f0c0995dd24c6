"""Methods the planners are compared with; no planner imports this package.

* :mod:`~contactplan.baselines.contact_implicit`: contact-implicit direct trajectory
  optimization of the pushing problem, solved locally from a straight-line guess.
* :mod:`~contactplan.baselines.metrics`: costs of a plan from its knots alone, the same for
  any planner.
"""
