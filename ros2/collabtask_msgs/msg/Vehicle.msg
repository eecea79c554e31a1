# A team member that performs tasks, as its telemetry (or, without it, the protocol) places it.

string id
# Its vehicle kind ("unknown" without telemetry).
string kind
# False once presumed lost.
bool alive
# True when drawn where its reports imply, not where telemetry says.
bool modelled
# The part it performs next ("" if none).
string task
# Fuel left and a full tank, in its kind's unit (NaN: no fuel model).
float64 fuel
float64 fuel_capacity
