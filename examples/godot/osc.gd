# OSC 1.0 datagrams to messages, in plain GDScript: bundles (nested), int32, float32,
# strings, T/F. Every message is handed to `target.on_osc(address, args)`.
extends Reference

var target: Object


func _init(receiver: Object) -> void:
	target = receiver


func parse(data: PoolByteArray) -> void:
	var buffer := StreamPeerBuffer.new()
	buffer.big_endian = true
	buffer.data_array = data
	_element(data, buffer, 0, data.size(), 0)


func _element(data: PoolByteArray, buffer: StreamPeerBuffer, start: int, end: int, depth: int) -> void:
	var head = _string(data, start, end)
	if head[0] == "#bundle":
		if depth > 8:
			return
		var pos: int = head[1] + 8  # the time tag
		while pos + 4 <= end:
			buffer.seek(pos)
			var size: int = buffer.get_32()
			if size <= 0 or pos + 4 + size > end:
				return  # malformed: ignore the rest
			_element(data, buffer, pos + 4, pos + 4 + size, depth + 1)
			pos += 4 + size
	elif head[0].begins_with("/"):
		_message(head[0], data, buffer, head[1], end)


func _message(address: String, data: PoolByteArray, buffer: StreamPeerBuffer, start: int, end: int) -> void:
	var tags = _string(data, start, end)
	if not tags[0].begins_with(","):
		return
	var pos: int = tags[1]
	var args := []
	for tag in tags[0].substr(1, tags[0].length() - 1):
		if tag == "i" or tag == "f":
			if pos + 4 > end:
				return
			buffer.seek(pos)
			args.append(buffer.get_32() if tag == "i" else buffer.get_float())
			pos += 4
		elif tag == "s":
			var text = _string(data, pos, end)
			args.append(text[0])
			pos = text[1]
		elif tag == "T" or tag == "F":
			args.append(tag == "T")
		else:
			return  # a type this receiver does not read
	target.on_osc(address, args)


# [text, position after its padding] of the NUL-terminated string at `start`
func _string(data: PoolByteArray, start: int, end: int) -> Array:
	var stop := start
	while stop < end and data[stop] != 0:
		stop += 1
	var text := ""
	if stop > start:
		text = data.subarray(start, stop - 1).get_string_from_utf8()
	return [text, start + ((stop - start) / 4 + 1) * 4]
