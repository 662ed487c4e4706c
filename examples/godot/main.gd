# Listens for VMC on UDP (PacketPeerUDP), drives the Character skeleton and prints one line
# per frame, so a person (or a test) can see what arrived:
#   FWD listening <port>
#   FWD frame <time> <bones> <hips x> <hips y> <hips z>     (hips in Godot world metres)
#   FWD done <frames>
# Environment: FWD_VMC_PORT (39539), FWD_VMC_IDLE_S (quit this long after the last packet,
# 0 = never), FWD_VMC_TIMEOUT_S (quit after this long in any case, 0 = never).
extends Spatial

const Osc = preload("res://osc.gd")

var udp := PacketPeerUDP.new()
var osc
var frames := 0
var frame_time = null
var frame_root := []
var frame_bones := {}
var last_packet_ms := 0
var idle_ms := 0
var timeout_ms := 0


func _ready() -> void:
	Engine.target_fps = 240  # headless: poll often without spinning a core
	osc = Osc.new(self)
	var port := int(_setting("FWD_VMC_PORT", "39539"))
	idle_ms = int(float(_setting("FWD_VMC_IDLE_S", "0")) * 1000.0)
	timeout_ms = int(float(_setting("FWD_VMC_TIMEOUT_S", "0")) * 1000.0)
	var error := udp.listen(port, "127.0.0.1")
	if error != OK:
		print("FWD error cannot listen on 127.0.0.1:%d (error %d)" % [port, error])
		get_tree().quit(1)
		return
	print("FWD listening %d" % port)


func _setting(name: String, default: String) -> String:
	return OS.get_environment(name) if OS.has_environment(name) else default


func _process(_delta: float) -> void:
	while udp.get_available_packet_count() > 0:
		osc.parse(udp.get_packet())
		last_packet_ms = OS.get_ticks_msec()
	var now := OS.get_ticks_msec()
	var idle := idle_ms > 0 and last_packet_ms > 0 and now - last_packet_ms > idle_ms
	if idle or (timeout_ms > 0 and now > timeout_ms):
		_flush()
		print("FWD done %d" % frames)
		get_tree().quit(0)


# called by osc.gd for every message; a frame is everything sent with one /VMC/Ext/T
func on_osc(address: String, args: Array) -> void:
	if address == "/VMC/Ext/T" and args.size() >= 1:
		if frame_time != null and args[0] != frame_time:
			_flush()
		frame_time = args[0]
	elif address == "/VMC/Ext/Root/Pos" and args.size() >= 8:
		frame_root = args.slice(1, 7)
	elif address == "/VMC/Ext/Bone/Pos" and args.size() >= 8:
		frame_bones[args[0]] = args.slice(1, 7)


func _flush() -> void:
	if frame_time == null or frame_root.empty() or not frame_bones.has("Hips"):
		return
	$Character.apply_frame(frame_root, frame_bones)
	var hips: Vector3 = $Character.bone_world_position("Hips")
	# the camera follows from the side, 5 m away
	$Camera.look_at_from_position(hips + Vector3(4.0, 1.5, 3.0), hips, Vector3.UP)
	frames += 1
	print("FWD frame %f %d %f %f %f" % [frame_time, frame_bones.size(), hips.x, hips.y, hips.z])
	frame_time = null
	frame_root = []
	frame_bones = {}
