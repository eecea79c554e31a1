# A command to the team on collabtask/command; answered on collabtask/command_result.

uint8 INJECT=1
uint8 RETRACT=2
uint8 MODIFY=3

uint8 action
# Echoed in the result; a repeated id is answered again, not repeated.
string request_id
# RETRACT and MODIFY: the mission's group (or a part id GROUP/INDEX).
string group
# INJECT: the template or task kind; MODIFY: a new one, or "" to keep it.
string template
# INJECT: must be true; MODIFY: false keeps the target.
bool has_position
# The target, WGS84 degrees.
float64 latitude
float64 longitude
# Task parameters (priority, t_peer, duration, deadline, not_before), paired by index.
string[] param_names
float64[] param_values
