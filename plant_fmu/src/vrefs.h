/*
 * Value references of the FMU's variables.  The builder (plant_fmu/layout.py)
 * reads this file, so the modelDescription.xml and the C code share one
 * definition.  Each base type has its own numbering.
 */
#ifndef INTERAREA_VREFS_H
#define INTERAREA_VREFS_H

/* Real */
#define VR_STEP_SIZE 0      /* parameter: co-simulation fixed step (s) */
#define VR_FAULT_R 1        /* parameter: fault resistance (pu); 0 with X = 0: bolted */
#define VR_FAULT_X 2        /* parameter: fault reactance (pu) */
#define VR_SF_START 3       /* parameter: scheduled fault start (s) */
#define VR_SF_DUR 4         /* parameter: scheduled fault duration (s) */
#define VR_ST_TIME 5        /* parameter: scheduled opening time (s) */
#define VR_U_CSC 10         /* input */
#define VR_U_SVC 11
#define VR_U_CPS 12
#define VR_CSC_KC 20        /* outputs */
#define VR_SVC_B 21
#define VR_CPS_PHI 22
#define VR_STATE0 1000      /* + state index */
#define VR_DER0 3000        /* + state index */
#define VR_LINE0 10000      /* + 2 k: P of branch k, + 2 k + 1: Q */
#define VR_BUSV0 20000      /* + bus index: |V| */
#define VR_BUSA0 21000      /* + bus index: angle */
#define VR_MACH0 30000      /* + 10 g + {0 delta rel., 1 Pe, 2 Qe, 3 Efd} */

/* Integer */
#define VR_FAULT_BUS 0      /* input */
#define VR_SF_BUS 1         /* parameter: scheduled fault bus, 0 = none */

/* Boolean */
#define VR_FAULT_ACTIVE 0   /* input */
#define VR_INSERVICE0 100   /* + branch index: input */

/* String */
#define VR_ST_LINE 0        /* parameter: branch to open, "" = none */

#endif
