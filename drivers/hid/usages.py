"""HID usage constants and names (HID Usage Tables 1.4) for the pages digitizers use."""

from __future__ import annotations


def usage(page: int, ident: int) -> int:
    return (page << 16) | ident


PAGE_GENERIC_DESKTOP = 0x01
PAGE_BUTTON = 0x09
PAGE_DIGITIZER = 0x0D

# Generic Desktop
GD_POINTER = usage(0x01, 0x01)
GD_MOUSE = usage(0x01, 0x02)
GD_X = usage(0x01, 0x30)
GD_Y = usage(0x01, 0x31)

# Digitizers
DG_DIGITIZER = usage(0x0D, 0x01)
DG_PEN = usage(0x0D, 0x02)
DG_TOUCH_SCREEN = usage(0x0D, 0x04)
DG_TOUCH_PAD = usage(0x0D, 0x05)
DG_DEVICE_CONFIGURATION = usage(0x0D, 0x0E)
DG_STYLUS = usage(0x0D, 0x20)
DG_FINGER = usage(0x0D, 0x22)
DG_DEVICE_SETTINGS = usage(0x0D, 0x23)
DG_TIP_PRESSURE = usage(0x0D, 0x30)
DG_IN_RANGE = usage(0x0D, 0x32)
DG_TOUCH = usage(0x0D, 0x33)
DG_AZIMUTH = usage(0x0D, 0x3F)
DG_TIP_SWITCH = usage(0x0D, 0x42)
DG_CONFIDENCE = usage(0x0D, 0x47)
DG_WIDTH = usage(0x0D, 0x48)
DG_HEIGHT = usage(0x0D, 0x49)
DG_CONTACT_ID = usage(0x0D, 0x51)
DG_INPUT_MODE = usage(0x0D, 0x52)
DG_DEVICE_INDEX = usage(0x0D, 0x53)
DG_CONTACT_COUNT = usage(0x0D, 0x54)
DG_CONTACT_COUNT_MAX = usage(0x0D, 0x55)
DG_SCAN_TIME = usage(0x0D, 0x56)
DG_SURFACE_SWITCH = usage(0x0D, 0x57)
DG_BUTTON_SWITCH = usage(0x0D, 0x58)
DG_PAD_TYPE = usage(0x0D, 0x59)
DG_LATENCY_MODE = usage(0x0D, 0x60)
VENDOR_WIN8_BLOB = usage(0xFF00, 0xC5)

TOUCH_APPLICATIONS = frozenset({DG_TOUCH_SCREEN, DG_TOUCH_PAD})
DIGITIZER_APPLICATIONS = frozenset({DG_PEN, DG_TOUCH_SCREEN, DG_TOUCH_PAD})

PAGE_NAMES: dict[int, str] = {
    0x01: "Generic Desktop",
    0x02: "Simulation Controls",
    0x06: "Generic Device Controls",
    0x07: "Keyboard",
    0x08: "LED",
    0x09: "Button",
    0x0C: "Consumer",
    0x0D: "Digitizers",
    0x0F: "Physical Interface Device",
    0x14: "Auxiliary Display",
    0x20: "Sensors",
    0x59: "Lighting And Illumination",
    0x84: "Power Device",
    0x85: "Battery System",
}

USAGE_NAMES: dict[int, str] = {
    usage(0x01, 0x00): "Undefined",
    GD_POINTER: "Pointer",
    GD_MOUSE: "Mouse",
    usage(0x01, 0x04): "Joystick",
    usage(0x01, 0x05): "Gamepad",
    usage(0x01, 0x06): "Keyboard",
    usage(0x01, 0x07): "Keypad",
    usage(0x01, 0x08): "Multi-axis Controller",
    usage(0x01, 0x0E): "System Multi-Axis Controller",
    GD_X: "X",
    GD_Y: "Y",
    usage(0x01, 0x32): "Z",
    usage(0x01, 0x38): "Wheel",
    usage(0x01, 0x80): "System Control",
    usage(0x01, 0xC6): "Wireless Radio Button",
    usage(0x01, 0x0C): "Wireless Radio Controls",
    usage(0x0C, 0x01): "Consumer Control",
    usage(0x0D, 0x00): "Undefined",
    DG_DIGITIZER: "Digitizer",
    DG_PEN: "Pen",
    usage(0x0D, 0x03): "Light Pen",
    DG_TOUCH_SCREEN: "Touch Screen",
    DG_TOUCH_PAD: "Touch Pad",
    usage(0x0D, 0x06): "White Board",
    DG_DEVICE_CONFIGURATION: "Device Configuration",
    DG_STYLUS: "Stylus",
    usage(0x0D, 0x21): "Puck",
    DG_FINGER: "Finger",
    DG_DEVICE_SETTINGS: "Device Settings",
    DG_TIP_PRESSURE: "Tip Pressure",
    usage(0x0D, 0x31): "Barrel Pressure",
    DG_IN_RANGE: "In Range",
    DG_TOUCH: "Touch",
    usage(0x0D, 0x34): "Untouch",
    usage(0x0D, 0x35): "Tap",
    usage(0x0D, 0x3C): "Invert",
    usage(0x0D, 0x3D): "X Tilt",
    usage(0x0D, 0x3E): "Y Tilt",
    DG_AZIMUTH: "Azimuth",
    usage(0x0D, 0x40): "Altitude",
    usage(0x0D, 0x41): "Twist",
    DG_TIP_SWITCH: "Tip Switch",
    usage(0x0D, 0x43): "Secondary Tip Switch",
    usage(0x0D, 0x44): "Barrel Switch",
    usage(0x0D, 0x45): "Eraser",
    DG_CONFIDENCE: "Confidence",
    DG_WIDTH: "Width",
    DG_HEIGHT: "Height",
    DG_CONTACT_ID: "Contact Identifier",
    DG_INPUT_MODE: "Device Mode",
    DG_DEVICE_INDEX: "Device Identifier",
    DG_CONTACT_COUNT: "Contact Count",
    DG_CONTACT_COUNT_MAX: "Contact Count Maximum",
    DG_SCAN_TIME: "Scan Time",
    DG_SURFACE_SWITCH: "Surface Switch",
    DG_BUTTON_SWITCH: "Button Switch",
    DG_PAD_TYPE: "Pad Type",
    DG_LATENCY_MODE: "Latency Mode",
    usage(0x0D, 0x5B): "Transducer Serial Number",
    VENDOR_WIN8_BLOB: "Win8 Certification Blob",
}


def usage_name(value: int) -> str:
    """A readable name: the usage's own, ``Button N``, ``Vendor Usage N`` or hex."""
    name = USAGE_NAMES.get(value)
    if name is not None:
        return name
    page, ident = value >> 16, value & 0xFFFF
    if page == PAGE_BUTTON:
        return f"Button {ident}"
    if page == 0xFF00 and ident:
        return f"Vendor Usage {ident}"
    return f"0x{value:08x}"


def page_name(page: int) -> str:
    if page in PAGE_NAMES:
        return PAGE_NAMES[page]
    if page >= 0xFF00:
        return f"Vendor Defined Page 0x{page:04X}"
    return f"0x{page:04x}"
