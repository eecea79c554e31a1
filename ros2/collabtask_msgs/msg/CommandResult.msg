# The answer to a TaskCommand or a JSON command, on collabtask/command_result.

string request_id
bool success
# The mission's group (INJECT: the new one).
string group
# Why it was refused ("" on success).
string error
