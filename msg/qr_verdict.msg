# The QR node's verdict on one camera frame (the lockstep: one per frame, marker or
# none), so the planner uses the verdicts by the frame's stamp and knows it has them.
Header header        # stamp: the frame's (the instant it shows); frame_id: the camera's
string[] symbols     # the decoded texts, empty when no marker was read
