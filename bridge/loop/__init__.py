"""The closed loop: set-up, waypoints, sensing, plan adherence, flight log, pre-flight checks."""
