"""``uavsearch validate``: can the aircraft fly every turn the planner may order; what to change.

:mod:`~bridge.validation.turn_geometry` answers from geometry;
:mod:`~bridge.validation.flown_routes` flies the worst routes (:mod:`~bridge.validation.manoeuvres`,
:mod:`~bridge.validation.mined_routes`) and :mod:`~bridge.validation.whole_missions` whole
missions; :mod:`~bridge.validation.remedies` names the settings to change;
:mod:`~bridge.validation.report` gathers it all as JSON-ready data. The text the command prints
is :mod:`bridge.cli.validate_text`'s (docs/model/flight.md, "Validation").
"""
