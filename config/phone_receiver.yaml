# phone_receiver_node (README.md, "ROS API"; protocol: docs/phone-protocol.md). Every default shown.
source: phone             # phone (the uni_nav protocol) | opencv (~url: MJPEG over HTTP, RTSP, /dev/videoN)
url: ""                   # opencv only
bind_address: 0.0.0.0     # numeric address to listen on (the laptop's Wi-Fi address to restrict it)
port: 5600
key_file: ""              # required for source phone: the pre-shared key (`openssl rand -hex 32 > phone.key; chmod 600`)
max_frame_bytes: 8388608  # larger frames are refused before their body is read
decode_scale: 1           # 1, 2, 4, 8: camera/image_raw decoded at 1/N size (libjpeg DCT scaling)
frame_id: camera_optical
calibration_file: ""      # camera_calibration YAML; else the phone's intrinsics; else uncalibrated (K = 0)
stale_timeout: 0.5        # s without a published frame -> camera/stale true, diagnostics ERROR
stale_rate: 10.0          # Hz, camera/stale and diagnostics
handshake_timeout: 3.0    # s from connect to authenticated
idle_timeout: 3.0         # s without a complete message from the phone (stalled, half-open) -> disconnect
ping_interval: 0.25       # s between clock-sync pings
takeover_silence: 1.0     # s a silent source must be quiet before a new phone may replace it
open_timeout: 5.0         # opencv: open / read timeout, s
reconnect_max: 5.0        # opencv: longest reconnect backoff, s
jpeg_quality: 90          # opencv: camera/image_raw/compressed is encoded (only when subscribed)
# The phone's browser as the camera (README "Stream from a phone's browser in three steps"; docs/phone-protocol.md,
# "WebSocket transport"): an HTTPS page and a WebSocket carrying the same protocol, on a second port.
web_port: 0               # 0 = off; e.g. 8443. The URL (key in its #fragment) and a QR code are printed at start
web_host: ""              # host in that URL; "" = this machine's first non-loopback IPv4 address
tls_cert_file: ""         # PEM certificate; "" (with tls_key_file "") = self-signed, made on first start
tls_key_file: ""          # its PEM private key
tls_dir: ""               # where the self-signed pair is kept; "" = $ROS_HOME/uni_nav (default ~/.ros/uni_nav)
web_qr: true              # print the URL as a QR code on the terminal (needs Debian's qrencode)
