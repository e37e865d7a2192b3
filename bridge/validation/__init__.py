"""``uavsearch validate``: can the aircraft fly every turn the planner may order; what to change.

:mod:`~bridge.validation.flown_routes` checks the geometry and flies the worst routes
(:mod:`~bridge.validation.manoeuvres`, :mod:`~bridge.validation.mined_routes`),
:mod:`~bridge.validation.whole_missions` whole missions; :mod:`~bridge.validation.remedies` names
the settings to change (docs/model/flight.md, "Validation").
"""
