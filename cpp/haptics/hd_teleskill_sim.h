/* The subset of the OpenHaptics HD API (types, enum values, entry points) that the teleskill
 * Touch driver uses, as exported by the teleskill HD SIMULATOR (libHD_teleskill_sim.so).
 * Values as in OpenHaptics' hdDefines.h, checked against pip pyopenhaptics. With the real SDK
 * the driver includes <HD/hd.h> instead. */
#ifndef TELESKILL_HD_SIM_H
#define TELESKILL_HD_SIM_H
#ifdef __cplusplus
extern "C" {
#endif
typedef unsigned int HHD;
typedef unsigned int HDenum;
typedef unsigned int HDerror;
typedef unsigned int HDCallbackCode;
typedef unsigned long HDSchedulerHandle;
typedef unsigned short HDushort;
typedef int HDint;
typedef double HDdouble;
typedef const char* HDstring;
typedef unsigned char HDboolean;
typedef HDCallbackCode (*HDSchedulerCallback)(void*);
typedef struct {
  HDerror errorCode;
  int internalErrorCode;
  HHD hHD;
} HDErrorInfo;

/* values as in OpenHaptics' hdDefines.h (checked against pip pyopenhaptics) */
#define HD_SUCCESS 0x0000
#define HD_INVALID_ENUM 0x0100
#define HD_INVALID_VALUE 0x0101
#define HD_INVALID_OPERATION 0x0103
#define HD_BAD_HANDLE 0x0104
#define HD_EXCEEDED_MAX_FORCE 0x0201
#define HD_DEVICE_ALREADY_INITIATED 0x0301
#define HD_ILLEGAL_BEGIN 0x0400
#define HD_ILLEGAL_END 0x0401
#define HD_SCHEDULER_FULL 0x0501
#define HD_INVALID_HANDLE 0xFFFFFFFFu
#define HD_CALLBACK_DONE 0
#define HD_CALLBACK_CONTINUE 1
#define HD_CURRENT_BUTTONS 0x2000
#define HD_CURRENT_POSITION 0x2050
#define HD_CURRENT_VELOCITY 0x2051
#define HD_CURRENT_TRANSFORM 0x2052
#define HD_LAST_BUTTONS 0x2200
#define HD_LAST_POSITION 0x2250
#define HD_LAST_VELOCITY 0x2251
#define HD_LAST_TRANSFORM 0x2252
#define HD_DEVICE_MODEL_TYPE 0x2501
#define HD_DEVICE_VENDOR 0x2503
#define HD_DEVICE_SERIAL_NUMBER 0x2504
#define HD_INPUT_DOF 0x2553
#define HD_OUTPUT_DOF 0x2554
#define HD_UPDATE_RATE 0x2600
#define HD_NOMINAL_MAX_FORCE 0x2603
#define HD_NOMINAL_MAX_CONTINUOUS_FORCE 0x2604
#define HD_CURRENT_FORCE 0x2700
#define HD_LAST_FORCE 0x2800
#define HD_FORCE_OUTPUT 0x4000
#define HD_MAX_FORCE_CLAMPING 0x4001

#define HD_DEFAULT_DEVICE NULL
#define HD_MAX_SCHEDULER_PRIORITY 0xFFFF
#define HD_DEVICE_ERROR(e) ((e).errorCode != HD_SUCCESS)

HHD hdInitDevice(HDstring name);
void hdDisableDevice(HHD h);
HHD hdGetCurrentDevice(void);
void hdMakeCurrentDevice(HHD h);
void hdEnable(HDenum cap);
void hdDisable(HDenum cap);
HDboolean hdIsEnabled(HDenum cap);
void hdStartScheduler(void);
void hdStopScheduler(void);
HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void* data, HDushort priority);
void hdScheduleSynchronous(HDSchedulerCallback cb, void* data, HDushort priority);
void hdUnschedule(HDSchedulerHandle h);
void hdBeginFrame(HHD h);
void hdEndFrame(HHD h);
void hdGetDoublev(HDenum what, HDdouble* out);
void hdGetIntegerv(HDenum what, HDint* out);
void hdSetDoublev(HDenum what, const HDdouble* in);
HDstring hdGetString(HDenum what);
HDErrorInfo hdGetError(void);

/* simulator-only scripting */
void teleskill_hd_sim_set_hand(const double position[3], const double velocity[3], double stiffness, double damping);
void teleskill_hd_sim_set_buttons(int buttons);
void teleskill_hd_sim_state(double position[3], double velocity[3], double force[3], unsigned long* ticks, unsigned long* clamped);
void teleskill_hd_sim_set_plant(double mass, double damping);
#ifdef __cplusplus
}
#endif
#endif
