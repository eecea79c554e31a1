# The whole team as the bridge sees it, published on collabtask/state (transient local).
# header.frame_id names the ENU frame that x/y are in; header.stamp is when.

std_msgs/Header header
# The team's declared origin (WGS84), the ENU frame's (0, 0, 0); geographic is false
# (and the origin NaN) for a team that declares none.
bool geographic
float64 origin_latitude
float64 origin_longitude
float64 origin_altitude
Vehicle[] vehicles
Mission[] missions
Alert[] alerts
# Commands from the graph the bridge refused, in all and by reason.
uint32 refused
string[] refusal_reasons
uint32[] refusal_counts
