/*
 * A C client of the mmae robot: prints the laser scans on mmae/scan.
 *
 * It opens the publish-subscribe service and its event service with the type details and QoS
 * from mmae_ipc.h, attaches the event listener to a WaitSet with a deadline, and prints every
 * scan, or a line when none came within the deadline. Build: see README.md beside this file.
 *
 * usage: mmae_scan_subscriber [PREFIX]
 */
#include "iox2/iceoryx2.h"
#include "mmae_ipc.h"

#include <math.h>
#include <stdalign.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define DEADLINE_NS 500000000u /* 500 ms without a scan is worth a line */

struct context {
    iox2_waitset_guard_h_ref guard;
    iox2_listener_h_ref listener;
    iox2_subscriber_h_ref subscriber;
};

static void print_scan(const mmae_laser_scan_t* scan) {
    int nearest = -1;
    for (int i = 0; i < MMAE_LASER_SCAN_BEAMS; ++i) {
        float r = scan->ranges_m[i];
        /* valid: finite and within 0..range_max_m; INFINITY and NaN mark invalid beams */
        if (isfinite(r) && r >= 0.0f && r <= scan->range_max_m
            && (nearest < 0 || r < scan->ranges_m[nearest])) {
            nearest = i;
        }
    }
    printf("scan %llu: %u invalid beams, flags 0x%x",
           (unsigned long long) scan->seq,
           (unsigned) scan->invalid_beams,
           (unsigned) scan->flags);
    if (nearest >= 0) {
        float angle = scan->angle_min_rad + (float) nearest * scan->angle_increment_rad;
        printf(", nearest %.2f m at %+.0f deg", scan->ranges_m[nearest], angle * 180.0f / 3.14159265f);
    }
    printf("\n");
}

static iox2_callback_progression_e on_event(iox2_waitset_attachment_id_h id, void* user) {
    struct context* ctx = (struct context*) user;

    if (iox2_waitset_attachment_id_has_missed_deadline(&id, ctx->guard)) {
        printf("no scan for %u ms\n", DEADLINE_NS / 1000000u);
    }
    if (iox2_waitset_attachment_id_has_event_from(&id, ctx->guard)) {
        /* Drain the listener, or the WaitSet keeps waking up. */
        iox2_event_id_t event_id;
        bool has_event = false;
        do {
            if (iox2_listener_try_wait_one(ctx->listener, &event_id, &has_event) != IOX2_OK) {
                printf("cannot read events of " MMAE_SERVICE_SCAN_EVENT "\n");
                break;
            }
        } while (has_event);
    }
    /* A late start may find the history scan without a notification: always look. */
    for (;;) {
        iox2_sample_h sample = NULL;
        if (iox2_subscriber_receive(ctx->subscriber, NULL, &sample) != IOX2_OK) {
            printf("cannot receive on " MMAE_SERVICE_SCAN "\n");
            break;
        }
        if (sample == NULL) {
            break;
        }
        const mmae_laser_scan_t* scan = NULL;
        iox2_sample_payload(&sample, (const void**) &scan, NULL);
        print_scan(scan);
        iox2_sample_drop(sample);
    }

    iox2_waitset_attachment_id_drop(id);
    return iox2_callback_progression_e_CONTINUE;
}

/* "<prefix>/<name>" or just "<name>". */
static int make_name(char* out, size_t len, const char* prefix, const char* name) {
    int n = (prefix && prefix[0]) ? snprintf(out, len, "%s/%s", prefix, name) : snprintf(out, len, "%s", name);
    return (n > 0 && (size_t) n < len) ? n : -1;
}

int main(int argc, char** argv) {
    const char* prefix = argc > 1 ? argv[1] : "";
    char data_name[256];
    char event_name[256];
    if (make_name(data_name, sizeof data_name, prefix, MMAE_SERVICE_SCAN) < 0
        || make_name(event_name, sizeof event_name, prefix, MMAE_SERVICE_SCAN_EVENT) < 0) {
        printf("prefix too long\n");
        return 1;
    }

    int rc = 1;
    iox2_node_builder_h node_builder = iox2_node_builder_new(NULL);
    iox2_node_h node = NULL;
    if (iox2_node_builder_create(node_builder, NULL, iox2_service_type_e_IPC, &node) != IOX2_OK) {
        printf("cannot create node\n");
        return 1;
    }

    /* ---- publish-subscribe service: type details and QoS exactly as mmae_ipc.h says ---- */
    iox2_service_name_h data_service_name = NULL;
    if (iox2_service_name_new(NULL, data_name, strlen(data_name), &data_service_name) != IOX2_OK) {
        printf("invalid service name %s\n", data_name);
        goto drop_node;
    }
    iox2_service_builder_h builder = iox2_node_service_builder(&node, NULL, iox2_cast_service_name_ptr(data_service_name));
    iox2_service_builder_pub_sub_h pub_sub = iox2_service_builder_pub_sub(builder);
    if (iox2_service_builder_pub_sub_set_payload_type_details(&pub_sub,
                                                              iox2_type_variant_e_FIXED_SIZE,
                                                              MMAE_TYPE_NAME_LASER_SCAN,
                                                              strlen(MMAE_TYPE_NAME_LASER_SCAN),
                                                              sizeof(mmae_laser_scan_t),
                                                              alignof(mmae_laser_scan_t))
            != IOX2_OK
        || iox2_service_builder_pub_sub_set_user_header_type_details(&pub_sub,
                                                                     iox2_type_variant_e_FIXED_SIZE,
                                                                     MMAE_USER_HEADER_TYPE_NAME,
                                                                     strlen(MMAE_USER_HEADER_TYPE_NAME),
                                                                     MMAE_USER_HEADER_SIZE,
                                                                     MMAE_USER_HEADER_ALIGNMENT)
               != IOX2_OK) {
        printf("cannot set type details\n");
        goto drop_data_name;
    }
    iox2_service_builder_pub_sub_set_history_size(&pub_sub, MMAE_QOS_SCAN_HISTORY_SIZE);
    iox2_service_builder_pub_sub_set_subscriber_max_buffer_size(&pub_sub, MMAE_QOS_SCAN_SUBSCRIBER_MAX_BUFFER_SIZE);
    iox2_service_builder_pub_sub_set_subscriber_max_borrowed_samples(&pub_sub,
                                                                     MMAE_QOS_SCAN_SUBSCRIBER_MAX_BORROWED_SAMPLES);
    iox2_service_builder_pub_sub_set_max_publishers(&pub_sub, MMAE_QOS_SCAN_MAX_PUBLISHERS);
    iox2_service_builder_pub_sub_set_max_subscribers(&pub_sub, MMAE_QOS_SCAN_MAX_SUBSCRIBERS);
    iox2_service_builder_pub_sub_set_max_nodes(&pub_sub, MMAE_QOS_SCAN_MAX_NODES);
    iox2_service_builder_pub_sub_set_enable_safe_overflow(&pub_sub, MMAE_QOS_SCAN_ENABLE_SAFE_OVERFLOW);
    iox2_port_factory_pub_sub_h data_service = NULL;
    int err = iox2_service_builder_pub_sub_open_or_create(pub_sub, NULL, &data_service);
    if (err != IOX2_OK) {
        printf("cannot open %s: %s\n", data_name, iox2_pub_sub_open_or_create_error_string(err));
        goto drop_data_name;
    }

    /* ---- event service beside it ---- */
    iox2_service_name_h event_service_name = NULL;
    if (iox2_service_name_new(NULL, event_name, strlen(event_name), &event_service_name) != IOX2_OK) {
        printf("invalid service name %s\n", event_name);
        goto drop_data_service;
    }
    iox2_service_builder_h event_builder =
        iox2_node_service_builder(&node, NULL, iox2_cast_service_name_ptr(event_service_name));
    iox2_service_builder_event_h event = iox2_service_builder_event(event_builder);
    iox2_service_builder_event_set_max_notifiers(&event, MMAE_QOS_SCAN_MAX_PUBLISHERS);
    iox2_service_builder_event_set_max_listeners(&event, MMAE_QOS_SCAN_MAX_SUBSCRIBERS);
    iox2_service_builder_event_set_max_nodes(&event, MMAE_QOS_SCAN_MAX_NODES);
    iox2_service_builder_event_set_event_id_max_value(&event, MMAE_EVENT_ID_MAX_VALUE);
    iox2_service_builder_event_set_notifier_created_event(&event, MMAE_EVENT_ID_PUBLISHER_CREATED);
    iox2_service_builder_event_set_notifier_dropped_event(&event, MMAE_EVENT_ID_PUBLISHER_DROPPED);
    iox2_service_builder_event_set_notifier_dead_event(&event, MMAE_EVENT_ID_PUBLISHER_DEAD);
    iox2_service_builder_event_disable_deadline(&event);
    iox2_port_factory_event_h event_service = NULL;
    err = iox2_service_builder_event_open_or_create(event, NULL, &event_service);
    if (err != IOX2_OK) {
        printf("cannot open %s: %s\n", event_name, iox2_event_open_or_create_error_string(err));
        goto drop_event_name;
    }

    /* ---- ports ---- */
    iox2_port_factory_subscriber_builder_h subscriber_builder =
        iox2_port_factory_pub_sub_subscriber_builder(&data_service, NULL);
    iox2_subscriber_h subscriber = NULL;
    if (iox2_port_factory_subscriber_builder_create(subscriber_builder, NULL, &subscriber) != IOX2_OK) {
        printf("cannot create subscriber\n");
        goto drop_event_service;
    }
    iox2_port_factory_listener_builder_h listener_builder = iox2_port_factory_event_listener_builder(&event_service, NULL);
    iox2_listener_h listener = NULL;
    if (iox2_port_factory_listener_builder_create(listener_builder, NULL, &listener) != IOX2_OK) {
        printf("cannot create listener\n");
        goto drop_subscriber;
    }

    /* ---- wait ---- */
    iox2_waitset_builder_h waitset_builder = NULL;
    iox2_waitset_builder_new(NULL, &waitset_builder);
    iox2_waitset_h waitset = NULL;
    if (iox2_waitset_builder_create(waitset_builder, iox2_service_type_e_IPC, NULL, &waitset) != IOX2_OK) {
        printf("cannot create waitset\n");
        goto drop_listener;
    }
    iox2_waitset_guard_h guard = NULL;
    if (iox2_waitset_attach_deadline(
            &waitset, iox2_listener_get_file_descriptor(&listener), 0, DEADLINE_NS, NULL, &guard)
        != IOX2_OK) {
        printf("cannot attach the listener\n");
        goto drop_waitset;
    }

    printf("waiting for scans on %s\n", data_name);
    struct context ctx = { &guard, &listener, &subscriber };
    iox2_waitset_run_result_e result = iox2_waitset_run_result_e_STOP_REQUEST;
    /* Runs until SIGINT or SIGTERM. */
    if (iox2_waitset_wait_and_process(&waitset, on_event, &ctx, &result) == IOX2_OK) {
        rc = 0;
    }

    iox2_waitset_guard_drop(guard);
drop_waitset:
    iox2_waitset_drop(waitset);
drop_listener:
    iox2_listener_drop(listener);
drop_subscriber:
    iox2_subscriber_drop(subscriber);
drop_event_service:
    iox2_port_factory_event_drop(event_service);
drop_event_name:
    iox2_service_name_drop(event_service_name);
drop_data_service:
    iox2_port_factory_pub_sub_drop(data_service);
drop_data_name:
    iox2_service_name_drop(data_service_name);
drop_node:
    iox2_node_drop(node);
    return rc;
}
