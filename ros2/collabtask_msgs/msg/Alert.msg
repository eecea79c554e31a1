# One of the team's alerts (a lost vehicle, a challenged part, a failed mission...).

# Stable id: KIND:GROUP:INDEX[:SUBJECT].
string id
string kind
# info | warning | critical
string severity
# The group and part it is about ("" / -1: none).
string group
int32 index
# The node that raised it, the mission's label and what happened, in words.
string node
string mission
string detail
# How often it happened, and when last.
uint32 count
builtin_interfaces/Time last
# True once an operator acknowledged it.
bool acked
