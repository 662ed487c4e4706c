"""HID multitouch digitizers: pure descriptor model and report decoder, thin backends."""
