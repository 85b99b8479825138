# the IE-arm recipe on 100 random planar chains of 2-8 links (lengths up to 3:1, random limits), a random reachable target each; --set torque=true
