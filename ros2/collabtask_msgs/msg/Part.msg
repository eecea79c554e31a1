# One executable part of a mission: a role of its template (collabtask docs/ros2.md).

# The part's task id, GROUP/INDEX.
string id
# The role's name (verify, act, assess, ...), else the task kind.
string name
# The task kind.
string kind
# offered | soliciting | assigned | executing | done | failed | retracted
string state
# The vehicle awarded the part ("" before an award).
string assignee
# The target, WGS84 degrees (NaN in a team without an origin).
float64 latitude
float64 longitude
# The target in the state's ENU frame: metres east and north of the team origin.
float64 x
float64 y
# True once the part has an awarded time.
bool has_time
# The awarded time at the target (zero while has_time is false).
builtin_interfaces/Time time
# The awarded approach as a true bearing, degrees clockwise from north (NaN: none).
float64 bearing_deg
# Seconds the assignee stays busy after its time.
float64 duration
# Why the team gave the part up ("" unless it did).
string failed
