# A Skeleton driven by VMC frames: bones made from the first frame's local positions (the
# sender's T-pose rest), then each frame's local rotations (and the hips' position) and
# the root's pose on this node. VMC is Unity's convention (left-handed, Y up, metres);
# Godot is right-handed with Y up, so X is mirrored back: position (-x, y, z), rotation
# (x, -y, -z, w).
extends Skeleton

const PARENTS := {
	"Hips": "", "Spine": "Hips", "Chest": "Spine", "Neck": "Chest", "Head": "Neck",
	"LeftUpperLeg": "Hips", "LeftLowerLeg": "LeftUpperLeg", "LeftFoot": "LeftLowerLeg", "LeftToes": "LeftFoot",
	"RightUpperLeg": "Hips", "RightLowerLeg": "RightUpperLeg", "RightFoot": "RightLowerLeg", "RightToes": "RightFoot",
	"LeftShoulder": "Chest", "LeftUpperArm": "LeftShoulder", "LeftLowerArm": "LeftUpperArm", "LeftHand": "LeftLowerArm",
	"RightShoulder": "Chest", "RightUpperArm": "RightShoulder", "RightLowerArm": "RightUpperArm",
	"RightHand": "RightLowerArm",
}
# parents before children
const ORDER := [
	"Hips", "Spine", "Chest", "Neck", "Head", "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "LeftToes",
	"RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToes", "LeftShoulder", "LeftUpperArm",
	"LeftLowerArm", "LeftHand", "RightShoulder", "RightUpperArm", "RightLowerArm", "RightHand",
]


static func position_of(values: Array) -> Vector3:
	return Vector3(-values[0], values[1], values[2])


static func rotation_of(values: Array) -> Quat:
	return Quat(values[3], -values[4], -values[5], values[6])


# `root` and each bone: the 7 floats of /VMC/Ext/Root/Pos and /VMC/Ext/Bone/Pos
func apply_frame(root: Array, bones: Dictionary) -> void:
	if get_bone_count() == 0:
		_build(bones)
	transform = Transform(Basis(rotation_of(root)), position_of(root))
	for name in bones:
		var index := find_bone(name)
		if index < 0:
			continue
		var offset := Vector3()
		if name == "Hips":  # the only bone whose position moves
			offset = position_of(bones[name]) - get_bone_rest(index).origin
		set_bone_pose(index, Transform(Basis(rotation_of(bones[name])), offset))


func _build(bones: Dictionary) -> void:
	for name in ORDER:
		if not bones.has(name):
			continue
		var index := get_bone_count()
		add_bone(name)
		var parent: String = PARENTS[name]
		while parent != "" and find_bone(parent) < 0:
			parent = PARENTS[parent]
		if parent != "":
			set_bone_parent(index, find_bone(parent))
		set_bone_rest(index, Transform(Basis(), position_of(bones[name])))
		_add_marker(name)


# a ball on every joint, so a window shows the character (no model needed)
func _add_marker(bone: String) -> void:
	var attachment := BoneAttachment.new()
	attachment.bone_name = bone
	var ball := MeshInstance.new()
	var mesh := SphereMesh.new()
	mesh.radius = 0.06 if bone != "Head" else 0.11
	mesh.height = mesh.radius * 2.0
	ball.mesh = mesh
	attachment.add_child(ball)
	add_child(attachment)


func bone_world_position(name: String) -> Vector3:
	var index := find_bone(name)
	return global_transform.xform(get_bone_global_pose(index).origin)
