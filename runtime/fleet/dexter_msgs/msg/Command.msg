# One command to a robot. Positions are metres in the site's frame.

uint8 MOVE_TO=0  # drive to (x, y)
uint8 START=1    # start the subtask named `subtask` where the robot is
uint8 STOP=2     # stop where it is

uint8 kind
float64 x
float64 y
string subtask
