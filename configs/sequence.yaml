# issue 4: a 4-DoF arm (100/140/180/80) touches t1, t2, t3 in the order preferred by the discrete model's C;
# t3 is moved just before the hand reaches it; one discrete step every 10 continuous steps. Every setting
# is the task's default.
