/*
 * mmae_ipc.h: the mmae message types, service names and QoS for C clients.
 *
 * The same structs as the Rust crate mmae-ipc (ipc/src), field for field, with the same
 * explicit padding; ipc/tests/c_layout.rs compiles this header and checks every size, offset
 * and constant against the Rust definitions. Open the services through iceoryx2's C bindings
 * with the type names, user header and QoS below, exactly: iceoryx2 refuses a payload whose
 * type name, size or alignment differ, and mmae processes refuse a service whose QoS differs.
 *
 * Units are SI (metres, seconds, radians); times are CLOCK_MONOTONIC nanoseconds.
 */
#ifndef MMAE_IPC_H
#define MMAE_IPC_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#define MMAE_STATIC_ASSERT(cond, msg) static_assert(cond, msg)
#else
#define MMAE_STATIC_ASSERT(cond, msg) _Static_assert(cond, msg)
#endif

/* ---- Service names: each topic is a publish-subscribe service and an event service -------- */

#define MMAE_SERVICE_SCAN "mmae/scan"
#define MMAE_SERVICE_SCAN_EVENT "mmae/scan/event"
#define MMAE_SERVICE_CMD_VEL "mmae/cmd_vel"
#define MMAE_SERVICE_CMD_VEL_EVENT "mmae/cmd_vel/event"
/* What the motor bridge sent to the robot (after limits and watchdog); QoS as MMAE_QOS_CMD_VEL_*. */
#define MMAE_SERVICE_CMD_VEL_EXECUTED "mmae/cmd_vel_executed"
#define MMAE_SERVICE_CMD_VEL_EXECUTED_EVENT "mmae/cmd_vel_executed/event"
#define MMAE_SERVICE_ODOM "mmae/odom"
#define MMAE_SERVICE_ODOM_EVENT "mmae/odom/event"
#define MMAE_SERVICE_STATUS "mmae/status"
#define MMAE_SERVICE_STATUS_EVENT "mmae/status/event"
/* The device emulator's true pose of the simulated robot; never on a real robot. */
#define MMAE_SERVICE_GROUND_TRUTH "mmae/ground_truth"
#define MMAE_SERVICE_GROUND_TRUTH_EVENT "mmae/ground_truth/event"
/* A prefixed setup (tests, several robots) puts "<prefix>/" in front of every name. */
#define MMAE_SERVICE_EVENT_SUFFIX "/event"

/* ---- iceoryx2 type details ---------------------------------------------------------------- */

/* Payload type names (iox2_service_builder_pub_sub_set_payload_type_details, FIXED_SIZE). */
#define MMAE_TYPE_NAME_LASER_SCAN "mmae::LaserScan"
#define MMAE_TYPE_NAME_VELOCITY_COMMAND "mmae::VelocityCommand"
#define MMAE_TYPE_NAME_ODOMETRY "mmae::Odometry"
#define MMAE_TYPE_NAME_NODE_STATUS "mmae::NodeStatus"
#define MMAE_TYPE_NAME_GROUND_TRUTH "mmae::GroundTruth"
/* No user header: the Rust side's unit type, "()" with size 0 and alignment 1. */
#define MMAE_USER_HEADER_TYPE_NAME "()"
#define MMAE_USER_HEADER_SIZE 0
#define MMAE_USER_HEADER_ALIGNMENT 1

/* ---- QoS of the publish-subscribe services ------------------------------------------------ */

#define MMAE_QOS_SCAN_HISTORY_SIZE 1
#define MMAE_QOS_SCAN_SUBSCRIBER_MAX_BUFFER_SIZE 8
#define MMAE_QOS_SCAN_SUBSCRIBER_MAX_BORROWED_SAMPLES 2
#define MMAE_QOS_SCAN_PUBLISHER_MAX_LOANED_SAMPLES 2
#define MMAE_QOS_SCAN_MAX_PUBLISHERS 2
#define MMAE_QOS_SCAN_MAX_SUBSCRIBERS 8
#define MMAE_QOS_SCAN_MAX_NODES 16
#define MMAE_QOS_SCAN_ENABLE_SAFE_OVERFLOW 1

#define MMAE_QOS_CMD_VEL_HISTORY_SIZE 0
#define MMAE_QOS_CMD_VEL_SUBSCRIBER_MAX_BUFFER_SIZE 4
#define MMAE_QOS_CMD_VEL_SUBSCRIBER_MAX_BORROWED_SAMPLES 2
#define MMAE_QOS_CMD_VEL_PUBLISHER_MAX_LOANED_SAMPLES 2
#define MMAE_QOS_CMD_VEL_MAX_PUBLISHERS 2
#define MMAE_QOS_CMD_VEL_MAX_SUBSCRIBERS 8
#define MMAE_QOS_CMD_VEL_MAX_NODES 16
#define MMAE_QOS_CMD_VEL_ENABLE_SAFE_OVERFLOW 1

#define MMAE_QOS_ODOM_HISTORY_SIZE 1
#define MMAE_QOS_ODOM_SUBSCRIBER_MAX_BUFFER_SIZE 8
#define MMAE_QOS_ODOM_SUBSCRIBER_MAX_BORROWED_SAMPLES 2
#define MMAE_QOS_ODOM_PUBLISHER_MAX_LOANED_SAMPLES 2
#define MMAE_QOS_ODOM_MAX_PUBLISHERS 2
#define MMAE_QOS_ODOM_MAX_SUBSCRIBERS 8
#define MMAE_QOS_ODOM_MAX_NODES 16
#define MMAE_QOS_ODOM_ENABLE_SAFE_OVERFLOW 1

#define MMAE_QOS_STATUS_HISTORY_SIZE 1
#define MMAE_QOS_STATUS_SUBSCRIBER_MAX_BUFFER_SIZE 16
#define MMAE_QOS_STATUS_SUBSCRIBER_MAX_BORROWED_SAMPLES 2
#define MMAE_QOS_STATUS_PUBLISHER_MAX_LOANED_SAMPLES 2
#define MMAE_QOS_STATUS_MAX_PUBLISHERS 8
#define MMAE_QOS_STATUS_MAX_SUBSCRIBERS 8
#define MMAE_QOS_STATUS_MAX_NODES 16
#define MMAE_QOS_STATUS_ENABLE_SAFE_OVERFLOW 1

#define MMAE_QOS_GROUND_TRUTH_HISTORY_SIZE 1
#define MMAE_QOS_GROUND_TRUTH_SUBSCRIBER_MAX_BUFFER_SIZE 8
#define MMAE_QOS_GROUND_TRUTH_SUBSCRIBER_MAX_BORROWED_SAMPLES 2
#define MMAE_QOS_GROUND_TRUTH_PUBLISHER_MAX_LOANED_SAMPLES 2
#define MMAE_QOS_GROUND_TRUTH_MAX_PUBLISHERS 2
#define MMAE_QOS_GROUND_TRUTH_MAX_SUBSCRIBERS 8
#define MMAE_QOS_GROUND_TRUTH_MAX_NODES 16
#define MMAE_QOS_GROUND_TRUTH_ENABLE_SAFE_OVERFLOW 1

/*
 * The event service of a topic: max notifiers = the topic's MAX_PUBLISHERS, max listeners =
 * its MAX_SUBSCRIBERS, max nodes = its MAX_NODES, event ids up to MMAE_EVENT_ID_MAX_VALUE,
 * notifier created/dropped/dead events as below, no deadline.
 */
#define MMAE_EVENT_ID_SAMPLE 0
#define MMAE_EVENT_ID_PUBLISHER_CREATED 1
#define MMAE_EVENT_ID_PUBLISHER_DROPPED 2
#define MMAE_EVENT_ID_PUBLISHER_DEAD 3
#define MMAE_EVENT_ID_MAX_VALUE 15

/* ---- Flags -------------------------------------------------------------------------------- */

#define MMAE_SCAN_FLAG_INVALID_BEAMS_PRESENT (1u << 0)
#define MMAE_SCAN_FLAG_FROM_REPLAY (1u << 1)
#define MMAE_SCAN_FLAG_FROM_EMULATOR (1u << 2)
#define MMAE_SCAN_FLAG_SIMULATED (1u << 3)

#define MMAE_CMD_FLAG_DEGRADED (1u << 0)
#define MMAE_CMD_FLAG_STOPPED_NO_DATA (1u << 1)
#define MMAE_CMD_FLAG_LOW_CONFIDENCE (1u << 2)
#define MMAE_CMD_FLAG_CLAMPED (1u << 3)
#define MMAE_CMD_FLAG_STOP (1u << 4)
#define MMAE_CMD_FLAG_SAFETY_LIMITED (1u << 5)

#define MMAE_ODOM_FLAG_STALL_LEFT (1u << 0)
#define MMAE_ODOM_FLAG_STALL_RIGHT (1u << 1)
#define MMAE_ODOM_FLAG_BUMPER_FRONT (1u << 2)
#define MMAE_ODOM_FLAG_BUMPER_REAR (1u << 3)
#define MMAE_ODOM_FLAG_MOTORS_ENABLED (1u << 4)
#define MMAE_ODOM_FLAG_WATCHDOG_STOPPED (1u << 5)
#define MMAE_ODOM_FLAG_LOW_BATTERY (1u << 6)
#define MMAE_ODOM_FLAG_POSE_RESET (1u << 7)
#define MMAE_ODOM_FLAG_FROM_EMULATOR (1u << 8)

#define MMAE_STATUS_FLAG_DEVICE_CONNECTED (1u << 0)
#define MMAE_STATUS_FLAG_INPUT_STALE (1u << 1)
#define MMAE_STATUS_FLAG_OUTPUT_SAFE_STOP (1u << 2)
#define MMAE_STATUS_FLAG_EMULATED (1u << 3)

#define MMAE_TRUTH_FLAG_IN_CONTACT (1u << 0)

/* ---- Enumerations stored as uint8_t ------------------------------------------------------- */

#define MMAE_CONTROL_MODE_ZCI 0
#define MMAE_CONTROL_MODE_PGCI 1
#define MMAE_CONTROL_MODE_SMAE 2
#define MMAE_CONTROL_MODE_TELEOP 3
#define MMAE_CONTROL_MODE_EXTERNAL 4

#define MMAE_LIFECYCLE_STARTING 0
#define MMAE_LIFECYCLE_RUNNING 1
#define MMAE_LIFECYCLE_DEGRADED 2
#define MMAE_LIFECYCLE_STOPPED 3
#define MMAE_LIFECYCLE_FAULT 4

/* ---- Messages ----------------------------------------------------------------------------- */

#define MMAE_LASER_SCAN_BEAMS 181

/*
 * One LMS200 sweep: 181 ranges over 180 degrees, beam i at angle_min_rad + i *
 * angle_increment_rad (counter-clockwise, beam 0 to the right). A beam is valid when finite and
 * within 0..range_max_m; INFINITY means no return (beyond range), NaN no usable measurement.
 * invalid_beams counts the invalid ones.
 */
typedef struct mmae_laser_scan {
    uint64_t stamp_ns;          /* measurement time, CLOCK_MONOTONIC ns */
    uint64_t seq;               /* +1 per scan from one publisher */
    float angle_min_rad;        /* angle of beam 0 */
    float angle_increment_rad;  /* angle between beams */
    float range_max_m;          /* largest measurable range */
    float ranges_m[MMAE_LASER_SCAN_BEAMS]; /* metres; INFINITY or NaN when invalid */
    uint32_t flags;             /* MMAE_SCAN_FLAG_* */
    uint16_t invalid_beams;     /* number of invalid beams */
    uint16_t _pad;              /* zero */
} mmae_laser_scan_t;

/* A velocity command for the differential-drive base. */
typedef struct mmae_velocity_command {
    uint64_t stamp_ns;          /* generation time, CLOCK_MONOTONIC ns */
    uint64_t seq;               /* +1 per command from one publisher */
    uint64_t input_stamp_ns;    /* stamp of the newest input it was computed from, 0 if none */
    float linear_mps;           /* forward velocity */
    float angular_rps;          /* rotational velocity, counter-clockwise positive */
    float confidence;           /* 0..1, NaN if not computed */
    uint32_t flags;             /* MMAE_CMD_FLAG_* */
    uint8_t mode;               /* MMAE_CONTROL_MODE_* */
    uint8_t _pad[7];            /* zero */
} mmae_velocity_command_t;

/* Pose, velocities and base state of the P3-DX from one SIP. */
typedef struct mmae_odometry {
    uint64_t stamp_ns;          /* SIP receive time, CLOCK_MONOTONIC ns */
    uint64_t seq;               /* +1 per message from one publisher */
    double x_m;                 /* odometry frame position, not wrapping */
    double y_m;
    double theta_rad;           /* heading, normalised to (-pi, pi] */
    float linear_mps;
    float angular_rps;          /* counter-clockwise positive */
    float left_wheel_mps;
    float right_wheel_mps;
    float battery_v;
    uint32_t flags;             /* MMAE_ODOM_FLAG_* */
    uint16_t bumpers;           /* bits 0..7 front segments (bit 0 leftmost), 8..15 rear */
    uint8_t _pad[6];            /* zero */
} mmae_odometry_t;

#define MMAE_NODE_STATUS_NODE_LEN 32
#define MMAE_NODE_STATUS_LAST_ERROR_LEN 64

/* Health report of one node. Text is UTF-8, NUL-padded, not terminated when full. */
typedef struct mmae_node_status {
    uint64_t stamp_ns;          /* report time, CLOCK_MONOTONIC ns */
    uint64_t seq;               /* +1 per report from one node */
    uint64_t started_ns;        /* node start time, CLOCK_MONOTONIC ns */
    uint64_t cycles;            /* main-loop cycles completed */
    uint64_t missed_deadlines;  /* cycles overrun or input deadline passed */
    uint64_t faults;            /* errors seen and handled */
    uint64_t reconnects;        /* device reopened / reconnected */
    uint64_t dropped_bytes;     /* bytes discarded while resynchronising */
    uint64_t messages_in;       /* messages received */
    uint64_t messages_out;      /* messages sent */
    uint32_t pid;               /* process id */
    uint32_t flags;             /* MMAE_STATUS_FLAG_* */
    uint8_t state;              /* MMAE_LIFECYCLE_* */
    uint8_t _pad[7];            /* zero */
    char node[MMAE_NODE_STATUS_NODE_LEN];             /* node name */
    char last_error[MMAE_NODE_STATUS_LAST_ERROR_LEN]; /* last error message, empty if none */
} mmae_node_status_t;

#define MMAE_GROUND_TRUTH_WORLD_LEN 256

/* The emulator's true state of the simulated robot, in the world's frame. */
typedef struct mmae_ground_truth {
    uint64_t stamp_ns;          /* state time, CLOCK_MONOTONIC ns */
    uint64_t seq;               /* +1 per message from one publisher */
    double x_m;                 /* world frame position */
    double y_m;
    double theta_rad;           /* heading, counter-clockwise from x */
    double distance_m;          /* driven since the emulator started */
    uint64_t collisions;        /* collisions since the emulator started */
    float linear_mps;
    float angular_rps;          /* counter-clockwise positive */
    uint32_t flags;             /* MMAE_TRUTH_FLAG_* */
    uint32_t _pad;              /* zero */
    char world[MMAE_GROUND_TRUTH_WORLD_LEN]; /* built-in world name or map file; UTF-8, NUL-padded */
} mmae_ground_truth_t;

MMAE_STATIC_ASSERT(sizeof(mmae_laser_scan_t) == 760, "mmae_laser_scan_t must be 760 bytes");
MMAE_STATIC_ASSERT(sizeof(mmae_velocity_command_t) == 48, "mmae_velocity_command_t must be 48 bytes");
MMAE_STATIC_ASSERT(sizeof(mmae_odometry_t) == 72, "mmae_odometry_t must be 72 bytes");
MMAE_STATIC_ASSERT(sizeof(mmae_node_status_t) == 192, "mmae_node_status_t must be 192 bytes");
MMAE_STATIC_ASSERT(sizeof(mmae_ground_truth_t) == 328, "mmae_ground_truth_t must be 328 bytes");

#ifdef __cplusplus
}
#endif

#endif /* MMAE_IPC_H */
