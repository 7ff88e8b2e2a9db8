# A command a robot could not carry out, and why.

Command command
string why
