# One mission (a composite task, the protocol's group) as the team knows it.

# The group id, e.g. "ros2#3f2a".
string group
# A short label for people.
string mission
# The template or task kind it was injected as.
string template
# offered | soliciting | assigned | executing | done | failed | retracted
string state
# The node leading it ("" while nobody is).
string lead
# The node that injected it.
string issuer
# Its request version (raised by each modification).
uint32 version
# The target, WGS84 degrees (NaN in a team without an origin), and in the ENU frame.
float64 latitude
float64 longitude
float64 x
float64 y
# When the bridge first heard of it.
builtin_interfaces/Time injected_at
# True once every part is final; finished_at is then when the last one was.
bool finished
builtin_interfaces/Time finished_at
Part[] parts
