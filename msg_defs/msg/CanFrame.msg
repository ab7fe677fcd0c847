# One raw CAN (or CAN FD) frame as seen on the rig's bus by can_bridge: every frame
# received is published on /rig/can/rx and every frame sent on /rig/can/tx, so a
# recording holds the rig's raw traffic next to the decoded topics.

# Values of `direction`.
uint8 DIRECTION_RX=0          # received from the bus
uint8 DIRECTION_TX=1          # sent to the bus by this node

std_msgs/Header header        # stamp: bus timestamp of the frame (ROS time, receive or send time); frame_id: CAN channel name (e.g. "can0", the slcan port)
uint32 id                     # arbitration id: 11-bit standard (0..0x7FF) or 29-bit extended (0..0x1FFFFFFF)
bool is_extended              # true: 29-bit extended id
bool is_remote                # true: remote transmission request (no data)
bool is_error                 # true: error frame reported by the interface
bool is_fd                    # true: CAN FD frame (up to 64 data bytes)
uint8 dlc                     # data length in bytes as received (0..8, 0..64 for CAN FD)
uint8[<=64] data              # payload bytes, len(data) == dlc
uint8 direction               # one of DIRECTION_*
