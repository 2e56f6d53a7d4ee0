# Raw audio samples from a recording (no standard ROS 1 audio message is packaged in Debian).
Header header
string format              # "pcm-s16" (interleaved, little-endian)
uint32 sample_rate         # Hz
uint32 number_of_channels
uint8[] data
