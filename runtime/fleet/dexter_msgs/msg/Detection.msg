# A feature of the environment that a robot found.

string kind             # the feature's kind, as the mission names it (`fire`, `victim`, ...)
string id               # stable across reports: the planner takes each id once
float64 x
float64 y
string attributes_json  # a JSON object of the feature's attributes ("{}" for none)
string by               # the robot that found it
